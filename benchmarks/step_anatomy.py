"""Where a distributed step's time and CPU go: the message timeline and CPU per thread.

    .venv/bin/python -m benchmarks.step_anatomy [--sizes 6,100] [--steps 40,12]

Each size runs distributed (boundaries; N = 6 is the base scenario, larger N the square block of
``bench_scale``) with message tracing on (``COVTRACK_TRACE``, ``runtime.trace``: every process
writes the CLOCK_MONOTONIC time of each message it sends and delivers) and reads every
process's and thread's CPU time (``/proc/PID/task/TID/stat``) at steps 2 and the last but one.
Printed, per size:

- the step's timeline: when, counted from the supervisor's first ``StepStart(k)`` send, the
  phases of step k start and end (median and p90 over the steps from 2 on);
- one hop's latency by message kind (send in one process to delivery in the other);
- the step's critical path: the chain of messages from its StepStart to its last Done (each
  send caused by the last delivery its process had before it), its hops by kind, and how much
  of it was in links (send to delivery) and inside processes (delivery to the next send);
- CPU per step by process kind and by thread (``python`` is the process's main thread, the
  others are Zenoh's runtime threads: ``rx-*``, ``tx-*``, ``net-*``, ``app-*``, ``acc-*``),
  how many cores that is on average, and CPU per frame (all CPU / frames sent).  The total is
  the processes' own counters (``/proc/PID/stat``); the per-thread counters of a process sum to
  ~17 % less (measured at N = 6 and 100; why was not traced), so the thread table shows
  shares, and its own sum is printed beside the total.

Nothing is asserted; numbers depend on the load (printed).  Tracing costs one list append per
message.
"""

from __future__ import annotations

import argparse
import bisect
import collections
import os
import statistics
import tempfile
import time
from pathlib import Path

TRACE = Path(tempfile.mkdtemp(prefix="covtrack-trace-"))
os.environ["COVTRACK_TRACE"] = str(TRACE)  # read when runtime.trace is imported


from benchmarks.bench_scale import (  # noqa: E402
    cpu_s,
    descendants,
    scenario,
    stat_cpu_s,
    stat_fields,
)
from covtrack.supervisor.output.rundir import read_metrics  # noqa: E402
from covtrack.supervisor.run import launch  # noqa: E402
from covtrack.supervisor.run.distributed import Timeouts  # noqa: E402
from tests.support.hooks import during_steps  # noqa: E402

KINDS = (b"agent", b"target", b"router", b"forkserver")
PHASES = (  # (label, first or last, who receives or sends, S or R, message kind)
    ("StepStart sent", max, "supervisor", "S", "StepStart"),
    ("StepStart delivered", max, "agent", "R", "StepStart"),
    ("Rect delivered", max, "agent", "R", "Rect"),
    ("AgentPos first sent", min, "agent", "S", "AgentPos"),
    ("AgentPos delivered", max, "agent", "R", "AgentPos"),
    ("Ghs first sent", min, "agent", "S", "Ghs"),
    ("Ghs delivered", max, "agent", "R", "Ghs"),
    ("Done first sent", min, "agent", "S", "Done"),
    ("Done delivered", max, "supervisor", "R", "Done"),
)


def _kind(pid: int, cmd: list[bytes]) -> str:
    if pid == os.getpid():
        return "supervisor"
    return next((k.decode() for k in KINDS for c in cmd[:6] if c == k or c.endswith(k)), "other")


def threads(pids: list[int]) -> dict[tuple[int, str], tuple[str, str, float]]:
    """{(pid, tid): (process kind, thread name, CPU s)} of ``pids``' threads."""
    out = {}
    for pid in pids:
        try:
            kind = _kind(pid, Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0"))
            for tid in os.listdir(f"/proc/{pid}/task"):
                path = f"/proc/{pid}/task/{tid}/comm"
                name = Path(path).read_text().strip()
                cpu = stat_cpu_s(stat_fields(f"/proc/{pid}/task/{tid}/stat"))
                out[(pid, tid)] = (kind, name, cpu)
        except OSError:
            continue
    return out


def run(n: int, steps: int) -> dict:
    """One traced distributed run; CPU samples at steps 2 and ``steps - 1``."""
    for f in TRACE.glob("*.tsv"):
        f.unlink()
    a, b, samples = 2, steps - 1, {}

    def during(k: int, _run) -> None:
        if k in (a, b):
            pids = descendants(os.getpid())
            samples[k] = (time.perf_counter(), threads(pids), cpu_s(pids))

    out = TRACE / f"run{n}"
    with during_steps(during):
        summary = launch.run_distributed(scenario(n, steps), out, f"anat{n}-{os.getpid()}",
                                         rerun="off", progress=True,
                                         timeouts=Timeouts(startup_s=300, step_s=300))
    rows = read_metrics(out)
    return {"n": n, "outcome": summary["outcome"], "samples": samples, "a": a, "b": b,
            "median": statistics.median(r["step_wall_ms"] for r in rows[1:]),
            "frames": statistics.mean(sum(v for k, v in r.items() if k.startswith("msgs_")
                                          and isinstance(v, int) and v > 0) for r in rows[a:b]),
            "events": events()}


def events() -> list[tuple]:
    """Every traced message: (t_ns, process, S|R, round, kind, peer), in time order."""
    ev = []
    for f in TRACE.glob("*.tsv"):
        kind, pid, _ = f.stem.split("-")
        for line in f.read_text().splitlines():
            t, way, rnd, k, pk, pi = line.split("\t")
            ev.append((int(t), f"{kind}{pid}", way, int(rnd), k, f"{pk}{pi}"))
    return sorted(ev)


def timeline(ev: list[tuple]) -> dict[str, list[float]]:
    """{phase: [ms from the first StepStart send, per step]} for the steps from 2 on."""
    by_round = collections.defaultdict(list)
    for e in ev:
        by_round[e[3]].append(e)
    out = collections.defaultdict(list)
    for rnd, es in sorted(by_round.items()):
        starts = [e[0] for e in es if e[1] == "supervisor0" and e[2] == "S"
                  and e[4] == "StepStart"]
        if rnd < 2000 or not starts:  # rounds are 1000 k + attempt
            continue
        t0 = min(starts)
        for label, pick, who, way, kind in PHASES:
            ts = [e[0] for e in es if e[1].startswith(who) and e[2] == way and e[4] == kind]
            if ts:
                out[label].append((pick(ts) - t0) / 1e6)
    return out


def hops(ev: list[tuple]) -> dict[str, list[float]]:
    """{kind: [µs from send to delivery]}, sends and deliveries of one link paired in order."""
    sent = collections.defaultdict(collections.deque)
    out = collections.defaultdict(list)
    for t, p, way, rnd, kind, peer in ev:
        if way == "S":
            sent[(p, peer, kind, rnd)].append(t)
        elif sent[(peer, p, kind, rnd)]:
            out[kind].append((t - sent[(peer, p, kind, rnd)].popleft()) / 1e3)
    return out


def _causes(ev: list[tuple]) -> tuple[dict[int, int], dict[str, list[tuple[int, int]]]]:
    """({delivery index: its send's index}, {process: [(t, index) of its deliveries]})."""
    sent, cause, got = collections.defaultdict(collections.deque), {}, collections.defaultdict(list)
    for i, (t, p, way, rnd, kind, peer) in enumerate(ev):
        if way == "S":
            sent[(p, peer, kind, rnd)].append(i)
            continue
        got[p].append((t, i))
        if sent[(peer, p, kind, rnd)]:
            cause[i] = sent[(peer, p, kind, rnd)].popleft()
    return cause, got


def critical_path(ev: list[tuple]) -> list[dict]:
    """Per step from 2 on, the chain of messages that ended it: from the last ``Done``
    delivered back (each send's cause is the last delivery its process had before it) to the
    ``StepStart`` it began with.  ``link``: ms from sends to deliveries, by kind; ``inside``:
    ms from a delivery to the send it caused; ``start``: ms from the first StepStart sent to
    the one on the path delivered."""
    cause, got = _causes(ev)
    out = []
    for rnd in sorted({e[3] for e in ev if e[3] >= 2000}):
        ends = [i for i, e in enumerate(ev) if e[3] == rnd and e[1] == "supervisor0"
                and e[2] == "R" and e[4] == "Done"]
        starts = [e[0] for e in ev if e[3] == rnd and e[1] == "supervisor0" and e[2] == "S"
                  and e[4] == "StepStart"]
        if not ends or not starts:
            continue
        i, hops, link, inside = ends[-1], collections.Counter(), collections.Counter(), 0.0
        while i in cause and ev[i][4] != "StepStart":
            s = cause[i]
            hops[ev[i][4]] += 1
            link[ev[i][4]] += (ev[i][0] - ev[s][0]) / 1e6
            earlier = got[ev[s][1]][:bisect.bisect_left(got[ev[s][1]], (ev[s][0], -1))]
            if not earlier:
                break
            inside += ev[s][0] - earlier[-1][0]
            i = earlier[-1][1]
        out.append({"hops": hops, "link": link, "inside": inside / 1e6,
                    "start": (ev[i][0] - min(starts)) / 1e6})
    return out


def _q(v: list[float], q: float) -> float:
    return sorted(v)[min(len(v) - 1, int(q * len(v)))]


def report(r: dict) -> None:
    (ta, ca, pa), (tb, cb, pb) = r["samples"][r["a"]], r["samples"][r["b"]]
    steps = r["b"] - r["a"]
    wall = (tb - ta) / steps * 1000
    print(f"\n## N = {r['n']}: {r['outcome']}, median {r['median']:.1f} ms/step, "
          f"{r['frames']:.0f} frames/step, load {os.getloadavg()[0]:.1f}\n")
    print("| phase of step k | median ms | p90 ms |\n|---|---|---|")
    for label, v in timeline(r["events"]).items():
        print(f"| {label} | {statistics.median(v):.1f} | {_q(v, 0.9):.1f} |")
    print("\n| message | hops | median µs | p90 µs |\n|---|---|---|---|")
    for kind, v in sorted(hops(r["events"]).items()):
        print(f"| {kind} | {len(v)} | {statistics.median(v):.0f} | {_q(v, 0.9):.0f} |")
    paths = critical_path(r["events"])
    if paths:
        kinds = sorted({k for p in paths for k in p["hops"]})
        print("\n| critical path (median over steps) | value |\n|---|---|")
        for k in kinds:
            print(f"| {k}: hops, ms in links (send to delivery) | "
                  f"{statistics.median(p['hops'][k] for p in paths):.0f}, "
                  f"{statistics.median(p['link'][k] for p in paths):.1f} |")
        for key, what in (("start", "its StepStart delivered, ms after the first sent"),
                          ("inside", "ms inside processes (delivery to the send it caused)")):
            print(f"| {what} | {statistics.median(p[key] for p in paths):.1f} |")
    per, procs = collections.Counter(), collections.defaultdict(set)
    for key, (kind, name, t) in cb.items():
        if key in ca:
            per[(kind, name if name == "python" else name.rstrip("0123456789-"))] += \
                (t - ca[key][2]) / steps * 1000
            procs[kind].add(key[0])
    total = (pb - pa) / steps * 1000  # the processes' own totals: the threads' run lower
    print(f"\nCPU {total:.0f} ms/step over a {wall:.0f} ms step = {total / wall:.2f} cores; "
          f"{1000 * total / max(r['frames'], 1):.0f} µs of CPU per frame sent (the threads "
          f"below: {sum(per.values()):.0f} ms/step)\n")
    print("| process kind (count) | thread | CPU ms/step | per process |\n|---|---|---|---|")
    for (kind, name), v in sorted(per.items(), key=lambda x: -x[1]):
        if v >= 0.05 * sum(per.values()) / len(per):
            print(f"| {kind} ({len(procs[kind])}) | {name} | {v:.1f} | "
                  f"{v / len(procs[kind]):.2f} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="6,100", help="agents, comma-separated")
    ap.add_argument("--steps", default="", help="steps per size (default 40 for N < 50, else 12)")
    args = ap.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]
    steps = [int(s) for s in args.steps.split(",")] if args.steps else \
        [40 if n < 50 else 12 for n in sizes]
    for n, k in zip(sizes, steps, strict=True):
        report(run(n, k))


if __name__ == "__main__":
    main()
