"""A small progress bar for long commands (stderr; one line, redrawn in place on a terminal)."""

from __future__ import annotations

import sys
import time


class Progress:
    def __init__(self, total: int, label: str = "steps", stream=None, enabled: bool = True):
        self.total, self.label, self.done = total, label, 0
        self.stream = stream or sys.stderr
        self.enabled = enabled
        self.tty = getattr(self.stream, "isatty", lambda: False)()
        self.t0 = time.perf_counter()
        self._last = 0.0

    def update(self, n: int = 1, note: str = "") -> None:
        self.done += n
        now = time.perf_counter()
        final = self.done >= self.total
        if not self.enabled or (not final and now - self._last < (0.1 if self.tty else 2.0)):
            return
        self._last = now
        frac = self.done / max(1, self.total)
        bar = "#" * int(30 * frac) + "." * (30 - int(30 * frac))
        rate = (now - self.t0) / max(1, self.done)
        line = f"[{bar}] {self.done}/{self.total} {self.label}  {rate * 1e3:.1f} ms each {note}"
        end = "\n" if final or not self.tty else ""
        self.stream.write(("\r" if self.tty else "") + line + end)
        self.stream.flush()
