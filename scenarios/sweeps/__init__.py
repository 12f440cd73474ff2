"""The shipped sweeps (``*.toml``), installed as package data: ``covtrack sweep NAME``."""
