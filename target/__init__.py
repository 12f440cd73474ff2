"""The aerial-robot process: a thin shell around the target protocol."""
