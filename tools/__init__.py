"""Maintenance commands of the repository (``python -m tools.layout_map``), Docker scripts."""
