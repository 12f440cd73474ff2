"""Studies: parametric sweeps and the sweep-file format."""
