"""A thread that wakes a loop blocked in a Zenoh channel's ``recv`` when its deadline passes.

Zenoh's channel handlers have no ``recv`` with a timeout; ``runtime.bus`` blocks on one and
gets its timeouts from this alarm, which calls the Bus's wake (a session-local put on the
channel) at the armed deadline if the loop is still blocked.
"""

import math
import threading
import time


class Alarm:
    """Wakes a loop blocked in its channel's ``recv`` once its deadline has passed.

    The loop calls ``arm(deadline)`` before blocking and ``disarm()`` after. The thread sleeps
    until the armed deadline and only wakes early when a nearer one is armed, so a loop that
    keeps re-arming later deadlines (a poll every 0.2 s) costs the thread a wake-up or two per
    period, not one per message. A wake that comes after the loop returned is harmless: the
    next ``get`` treats it as a spurious wake.
    """

    def __init__(self, wake) -> None:
        self._wake = wake
        self._cv = threading.Condition()
        self._deadline = math.inf
        self._blocked = False
        self._sleeping_until = math.inf
        self._stopped = False
        self._thread = threading.Thread(target=self._run, name="bus-alarm", daemon=True)
        self._thread.start()

    def arm(self, deadline: float) -> None:
        with self._cv:
            self._deadline, self._blocked = deadline, True
            if deadline < self._sleeping_until:
                self._cv.notify()

    def disarm(self) -> None:
        self._blocked = False

    def stop(self) -> None:
        with self._cv:
            self._stopped = True
            self._cv.notify()
        self._thread.join(timeout=1.0)

    def _run(self) -> None:
        with self._cv:
            while not self._stopped:
                now = time.monotonic()
                if self._blocked and self._deadline <= now:
                    self._blocked = False
                    self._wake()
                    continue
                self._sleeping_until = self._deadline if self._blocked else math.inf
                timeout = None if self._sleeping_until == math.inf else self._sleeping_until - now
                self._cv.wait(timeout)
