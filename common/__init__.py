"""covtrack common package."""
