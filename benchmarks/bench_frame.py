"""The Python cost of one frame, both ends, without Zenoh: what every robot pays per message.

    .venv/bin/python -m benchmarks.bench_frame [--repeat 20000]

A message goes ``Transport.send`` (encode, the link layer's frame, the link's key, the frame
encoded as ``Bus.publish`` does) and comes back through what the receiving ``Bus`` and
``Transport`` do (the frame decoded and validated, the key's sender tag checked, the link
layer's in-order delivery, the payload decoded and validated), up to the ``Delivery`` the
process loop hands to its protocol.  The Zenoh calls (``put``, the channel's ``recv``) are
left out: ``docs/performance.md`` gives their cost.  Kinds: the beacon, a lone GHS ``Test``,
a batch of three GHS messages, ``StepStart`` of a 100-agent run and ``Done``.

Prints the median over rounds of µs per message, send side and receive side, and Python
function calls per message (``sys.setprofile``-free count: ``cProfile`` on one extra round).
Nothing is asserted.
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import statistics
import time

from covtrack.common.protocol import ghs_messages as g
from covtrack.common.protocol import messages as m
from covtrack.runtime.transport import Transport

N_AGENTS, N_TARGETS = 100, 12


class _Bus:
    """The part of ``runtime.bus.Bus`` a Transport uses, with the wire kept in a list."""

    run_id = "bench"

    def __init__(self) -> None:
        self.wire: list[tuple[str, bytes]] = []

    def subscribe(self, _key: str) -> None:
        pass

    def publish(self, key: str, msg, wait: bool = True) -> None:
        self.wire.append((key, m.encode(msg)))

    def counters(self) -> dict:
        return {}


def _messages() -> dict[str, tuple[tuple[str, int], m.Message]]:
    w = (3.2, 4, 5)
    test = g.encode(g.Test(7, 1, w))
    batch = [g.encode(g.Report(7, w)), g.encode(g.Initiate(7, 2, w, g.State.FIND)),
             g.encode(g.Accept(7))]
    cell = tuple((1.0 + 0.1 * i, 2.0 - 0.05 * i) for i in range(12))
    ids = tuple(range(0, N_AGENTS, 5))
    return {
        "AgentPos": (("agent", 5), m.AgentPos(7, 4, (12.5, -3.25))),
        "Ghs (Test)": (("agent", 5), m.Ghs(7, 4, 5, tuple(test))),
        "Ghs (3 in one)": (("agent", 5), m.Ghs(7, 4, 5, tuple(tuple(b) for b in batch))),
        "StepStart": (("agent", 5), m.StepStart(7, (5,), tuple(range(N_AGENTS)), (), ids,
                                                (1.0, 2.0, 0.0))),
        "Done": (("supervisor", 0), m.Done(7, 4, (1.0, 2.0), (1.1, 2.1), (1.2, 2.2), cell,
                                           (1, 2, 3, 5, 6, 9), (5, 9), False, {"sent": 4})),
    }


def _pair() -> tuple[Transport, Transport]:
    kw = {"n_agents": N_AGENTS, "n_targets": N_TARGETS}
    return Transport(_Bus(), ("agent", 4), **kw), Transport(_Bus(), ("agent", 5), **kw)


def _round(kind_msg, repeat: int) -> tuple[float, float]:
    """(send µs, receive µs) per message over ``repeat`` messages on a fresh link."""
    dst, msg = kind_msg
    a, b = _pair()
    b.me = dst  # the receiver is whoever the message goes to
    b.endpoint.me = dst
    t0 = time.perf_counter()
    for _ in range(repeat):
        a.send(7, dst, msg)
    t1 = time.perf_counter()
    for key, payload in a.bus.wire:
        b._arrive(key, m.decode(payload, **b.limits))  # what Bus.get and Transport.get do
        b._ready.popleft()
    t2 = time.perf_counter()
    return (t1 - t0) / repeat * 1e6, (t2 - t1) / repeat * 1e6


def _calls(kind_msg, repeat: int = 200) -> float:
    prof = cProfile.Profile()
    prof.enable()
    _round(kind_msg, repeat)
    prof.disable()
    return pstats.Stats(prof).total_calls / repeat


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=20000, help="messages per round")
    ap.add_argument("--rounds", type=int, default=7)
    args = ap.parse_args()
    print("| message | send µs | receive µs | both µs | Python calls per message |")
    print("|---|---:|---:|---:|---:|")
    for name, kind_msg in _messages().items():
        runs = [_round(kind_msg, args.repeat) for _ in range(args.rounds)]
        s = statistics.median(r[0] for r in runs)
        r = statistics.median(r[1] for r in runs)
        print(f"| {name} | {s:.1f} | {r:.1f} | {s + r:.1f} | {_calls(kind_msg):.0f} |",
              flush=True)


if __name__ == "__main__":
    main()
