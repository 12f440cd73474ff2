"""Zenoh glue of every process: session/config, bus, transport, alarm, loop, router, low latency."""
