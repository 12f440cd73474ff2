"""Message timestamps for finding a step's critical path (off unless ``COVTRACK_TRACE`` is set).

With ``COVTRACK_TRACE=DIR`` every process writes ``DIR/<kind>-<id>-<pid>.tsv`` when its
transport closes: one line per message sent or delivered,
``t_ns  S|R  round  kind  peer_kind  peer_id``, with ``t_ns`` from ``CLOCK_MONOTONIC``
(one clock for every process of the machine).
``benchmarks/step_anatomy.py`` reads them.  Off, a send or delivery costs one attribute test.
"""

from __future__ import annotations

import os
import time

DIR = os.environ.get("COVTRACK_TRACE") or None


class Trace:
    def __init__(self, me: tuple[str, int]) -> None:
        self.me = me
        self.rows: list[tuple] = []

    def add(self, way: str, rnd: int, kind: str, peer: tuple[str, int]) -> None:
        self.rows.append((time.monotonic_ns(), way, rnd, kind, peer[0], peer[1]))

    def flush(self) -> None:
        if not self.rows:
            return
        path = os.path.join(DIR, f"{self.me[0]}-{self.me[1]}-{os.getpid()}.tsv")
        with open(path, "a", encoding="utf-8") as f:
            f.writelines("\t".join(map(str, r)) + "\n" for r in self.rows)
        self.rows = []


def tracer(me: tuple[str, int]) -> Trace | None:
    """A Trace for process ``me`` when tracing is on, else None."""
    return Trace(me) if DIR else None
