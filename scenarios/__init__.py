"""The shipped scenarios (``*.toml``), installed as package data: ``covtrack scenarios`` lists
them, ``covtrack run NAME`` runs one, ``covtrack scenarios --copy DIR`` copies them out."""
