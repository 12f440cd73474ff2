"""covtrack agent package."""
