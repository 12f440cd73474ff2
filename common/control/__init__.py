"""One agent's control: the Lloyd pipeline, the motion limit, Q(k) and the targets' trajectories."""
