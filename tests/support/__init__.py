"""Test-only helpers: the seeded asynchronous scheduler, the reference Voronoi cells."""
