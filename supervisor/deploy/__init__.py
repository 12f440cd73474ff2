"""Deployment: the docker compose generator."""
