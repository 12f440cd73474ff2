"""Opt-in low-latency mode: keep the CPUs out of idle states that are slow to leave.

A distributed step is a chain of small messages between processes that mostly sleep, so most of
its time is spent waking threads up.  On a virtual machine an idle vCPU halts and exits to the
hypervisor, and waking it again costs tens to hundreds of microseconds per hop
(``docs/performance.md`` has the figures: on the reference VM a Zenoh round trip through the
router takes ~650 µs with idle halts and ~110 µs without).  Linux's PM QoS interface lets a
process ask for a bound on that exit latency: while ``/dev/cpu_dma_latency`` is held open with
a value of 0, the cpuidle governor only uses states with no exit latency, so an idle CPU polls
instead of halting (see the kernel's ``Documentation/power/pm_qos_interface.rst``).

The price is power: the CPUs do not sleep while the request is held.  The request is held only
for the run and released when the run ends, however it ends (the kernel drops the request when
the file is closed, so even a killed process cannot leave it behind).  ``covtrack run`` (also
``resume`` and ``supervisor``) makes it only with ``--low-latency``, which insists: the run does
not start without it, saying why (the default is off; ``auto``, "when it can", stays for callers
that ask for it).  The device is root-only on most systems.  ``summary.json`` records whether
it was held (``low_latency``).  The Python API (``run_distributed``) makes it only when asked.
"""

from __future__ import annotations

import os
import struct
from collections.abc import Iterator
from contextlib import contextmanager

DEVICE = "/dev/cpu_dma_latency"


class LowLatencyUnavailable(RuntimeError):
    """The PM QoS request could not be made (no such device, or no permission)."""


AUTO = "auto"


def _open(device: str, max_latency_us: int) -> int:
    try:
        fd = os.open(device, os.O_WRONLY)
    except OSError as exc:
        raise LowLatencyUnavailable(
            f"--low-latency: cannot open {device}: {exc.strerror} (it needs Linux's PM QoS "
            "interface and write access to the device, usually root)") from None
    try:
        os.write(fd, struct.pack("=i", max_latency_us))
    except OSError as exc:
        os.close(fd)
        raise LowLatencyUnavailable(f"--low-latency: cannot write {device}: {exc.strerror}") \
            from None
    return fd


@contextmanager
def cpu_latency_request(mode: bool | str = True, max_latency_us: int = 0,
                        device: str | None = None) -> Iterator[bool]:
    """Hold a CPU wake-up latency bound of ``max_latency_us`` for the ``with`` block.

    ``mode``: True (make the request; LowLatencyUnavailable, naming the device and the reason,
    if it cannot be made), False (do nothing) or ``"auto"`` (make it if possible).  Yields
    whether a request is held.
    """
    if mode not in (True, False, AUTO) or (mode != AUTO and not isinstance(mode, bool)):
        raise ValueError(f"low-latency mode: expected True, False or 'auto', got {mode!r}")
    if isinstance(max_latency_us, bool) or not isinstance(max_latency_us, int) \
            or max_latency_us < 0:
        raise ValueError(f"max_latency_us: expected an int >= 0, got {max_latency_us!r}")
    if mode is False:
        yield False
        return
    try:
        fd = _open(device or DEVICE, max_latency_us)
    except LowLatencyUnavailable:
        if mode is True:
            raise
        fd = None
    try:
        yield fd is not None
    finally:
        if fd is not None:
            os.close(fd)


def unavailable_reason(device: str | None = None) -> str | None:
    """None if a request can be made here (it is made and released at once), else why not."""
    try:
        with cpu_latency_request(True, device=device):
            return None
    except LowLatencyUnavailable as exc:
        return str(exc)


def current_bound_us(device: str | None = None) -> int | None:
    """The bound the kernel applies now (the smallest request held), or None if unreadable."""
    try:
        with open(device or DEVICE, "rb") as f:
            return struct.unpack("=i", f.read(4))[0]
    except (OSError, struct.error):
        return None
