"""Output: the run directory, the recorder, the Rerun sink, plots, compare, progress."""
