"""The ground-robot process: a thin shell around the agent protocol."""
