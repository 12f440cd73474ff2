"""Opt-in low-latency mode: keep the CPUs out of idle states that are slow to leave.

A distributed step is a chain of small messages between processes that mostly sleep, so most of
its time is spent waking threads up.  On a virtual machine an idle vCPU halts and exits to the
hypervisor, and waking it again costs tens to hundreds of microseconds per hop
(``docs/performance.md`` has the figures: on the reference VM a Zenoh round trip through the
router takes ~650 µs with idle halts and ~110 µs without).  Linux's PM QoS interface lets a
process ask for a bound on that exit latency: while ``/dev/cpu_dma_latency`` is held open with
a value of 0, the cpuidle governor only uses states with no exit latency, so an idle CPU polls
instead of halting (see the kernel's ``Documentation/power/pm_qos_interface.rst``).

The price is power: the CPUs do not sleep while the request is held.  So it is off by default,
requested with ``covtrack run --low-latency`` (also ``resume`` and ``supervisor``), held only
for the run and released when the run ends, however it ends (the kernel drops the request when
the file is closed, so even a killed process cannot leave it behind).  The device is root-only
on most systems; without access the run does not start and the error says why.
"""

from __future__ import annotations

import os
import struct
from collections.abc import Iterator
from contextlib import contextmanager

DEVICE = "/dev/cpu_dma_latency"


class LowLatencyUnavailable(RuntimeError):
    """The PM QoS request could not be made (no such device, or no permission)."""


@contextmanager
def cpu_latency_request(enabled: bool = True, max_latency_us: int = 0,
                        device: str | None = None) -> Iterator[bool]:
    """Hold a CPU wake-up latency bound of ``max_latency_us`` for the ``with`` block.

    Yields whether a request is held (False when ``enabled`` is False).  Raises
    LowLatencyUnavailable, naming the device and the reason, if it cannot be made.
    """
    if not enabled:
        yield False
        return
    if isinstance(max_latency_us, bool) or not isinstance(max_latency_us, int) \
            or max_latency_us < 0:
        raise ValueError(f"max_latency_us: expected an int >= 0, got {max_latency_us!r}")
    device = device or DEVICE
    try:
        fd = os.open(device, os.O_WRONLY)
    except OSError as exc:
        raise LowLatencyUnavailable(
            f"--low-latency: cannot open {device}: {exc.strerror} (it needs Linux's PM QoS "
            "interface and write access to the device, usually root)") from None
    try:
        try:
            os.write(fd, struct.pack("=i", max_latency_us))
        except OSError as exc:
            raise LowLatencyUnavailable(
                f"--low-latency: cannot write {device}: {exc.strerror}") from None
        yield True
    finally:
        os.close(fd)


def current_bound_us(device: str | None = None) -> int | None:
    """The bound the kernel applies now (the smallest request held), or None if unreadable."""
    try:
        with open(device or DEVICE, "rb") as f:
            return struct.unpack("=i", f.read(4))[0]
    except (OSError, struct.error):
        return None
