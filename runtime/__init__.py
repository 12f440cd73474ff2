"""Zenoh glue of every process: session (configs), bus, transport, alarm, loop, lifetime (signals,
parent watch), router, low latency."""
