"""The shared vocabulary of every layer, defined once: points, process kinds and addresses.

A process is named by its kind and an integer id >= 0 (agent id, target id, 0 for the
supervisor): its address ``(kind, id)``.  Adding a kind means adding it to ``PROCESS_KINDS``.
"""

from __future__ import annotations

Point = tuple[float, float]  # [m] (x, y) in the world frame
Addr = tuple[str, int]  # (process kind, id)

PROCESS_KINDS = ("agent", "target", "supervisor")
SUPERVISOR: Addr = ("supervisor", 0)
