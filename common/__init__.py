"""The pure core: the paper's mathematics and every protocol as a state machine; no I/O, no
clock."""
