"""covtrack supervisor package."""
