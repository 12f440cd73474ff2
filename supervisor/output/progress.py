"""A small progress bar for long commands (stderr; one line, redrawn in place on a terminal).

    [############..................] 24/60 steps  1.1 s, ETA 1.5 s, 41.2 ms/step (median of 10)

Start-up is kept apart from the steps: ``ready(seconds)`` prints it on a line of its own (a
distributed run: until every process is present) and the steps are timed from then on.  The
bar shows the steps' elapsed time, an ETA and the recent step time: the median of the last
``recent`` steps, so neither start-up nor one slow step weighs on it for long.  On a terminal
the bar is redrawn at most every 0.1 s; elsewhere (a log) a line is written at most every 2 s,
the first one 2 s after start-up, and the last one always.  ``note(text)`` writes a line of
news above the bar without breaking it.  No progress
library is used, and robot processes never import this module (the supervisor draws it).
"""

from __future__ import annotations

import statistics
import sys
import time
from collections import deque


def duration(seconds: float) -> str:
    """``4.2 s``, ``3:07`` (min:s) or ``1:02:03`` (h:min:s)."""
    if seconds < 60:
        return f"{seconds:.1f} s"
    m, s = divmod(int(round(seconds)), 60)
    return f"{m}:{s:02d}" if m < 60 else f"{m // 60}:{m % 60:02d}:{s:02d}"


class Progress:
    def __init__(self, total: int, label: str = "steps", stream=None, enabled: bool = True,
                 *, recent: int = 10, clock=time.perf_counter):
        self.total, self.label, self.done = total, label, 0
        self.stream = stream or sys.stderr
        self.enabled = enabled
        self.tty = getattr(self.stream, "isatty", lambda: False)()
        self.clock = clock
        self.t0 = clock()
        self.t_steps = self._prev = self.t0  # until ready(): timed from here
        self.times: deque[float] = deque(maxlen=recent)
        self._last_draw = -1e300
        self._width = 0  # of the line drawn last (a terminal)
        self._open = False  # a bar is drawn on a terminal line not ended yet

    def ready(self, seconds: float | None = None, what: str = "start-up") -> None:
        """Start-up is over (it took ``seconds``, default: since this bar was made): one line,
        and the steps are timed from now."""
        now = self.clock()
        took = now - self.t0 if seconds is None else seconds
        self.t_steps = self._prev = now
        self._last_draw = now  # off a terminal the first bar comes 2 s on, not after step 1
        # (whose time, the first tree and the robots' first work, made an ETA 10x too long)
        if self.enabled:
            self.stream.write(f"{what}: {duration(took)}\n")
            self.stream.flush()

    def update(self, n: int = 1, note: str = "") -> None:
        now = self.clock()
        if n > 0:
            self.times.extend([(now - self._prev) / n] * min(n, self.times.maxlen or n))
        self._prev = now
        self.done += n
        final = self.done >= self.total
        if not self.enabled or (not final and now - self._last_draw < (0.1 if self.tty else 2.0)):
            return
        self._last_draw = now
        end = "\n" if final or not self.tty else ""
        line = self.line(now, note)
        if self.tty:  # redrawn in place: blank what a longer previous line left
            line = line.ljust(self._width)
            line, self._width = "\r" + line, len(line)
        self.stream.write(line + end)
        self.stream.flush()
        self._open = self.tty and not end

    def note(self, text: str) -> None:
        """One line of news (a lost or respawned process), written above the bar: on a
        terminal the bar's line is overwritten with it and the bar redrawn below; elsewhere,
        and with the bar off, the line alone."""
        if self._open:
            self.stream.write("\r" + text.ljust(self._width) + "\n")
            line = self.line(self.clock())
            self.stream.write(line)
            self._width = len(line)
        else:
            self.stream.write(text + "\n")
        self.stream.flush()

    def end(self) -> None:
        """End the terminal line a bar was drawn on (it is kept), so that whatever is written
        next (an error, the summary) starts on a line of its own; a no-op otherwise."""
        if self._open:
            self.stream.write("\n")
            self.stream.flush()
            self._open = False

    def line(self, now: float, note: str = "") -> str:
        """The bar as drawn at time ``now``."""
        frac = min(1.0, self.done / max(1, self.total))
        bar = "#" * int(30 * frac) + "." * (30 - int(30 * frac))
        each = statistics.median(self.times) if self.times else 0.0
        left = max(0, self.total - self.done)
        unit = self.label[:-1] if self.label.endswith("s") else self.label
        timing = (f"{duration(now - self.t_steps)}, "
                  + (f"ETA {duration(each * left)}, " if left else "")
                  + f"{each * 1e3:.1f} ms/{unit} (median of {len(self.times)})")
        return f"[{bar}] {self.done}/{self.total} {self.label}  {timing}" + (
            f"  {note}" if note else "")
