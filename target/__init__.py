"""covtrack target package."""
