"""Test-only helpers: the seeded asynchronous scheduler."""
