"""Protocols as pure state machines (agent, target, barrier, GHS), their messages and link layer."""
