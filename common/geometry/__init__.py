"""Geometry of one agent's coverage region: Voronoi cells with Cao's criterion, centroids, MST."""
