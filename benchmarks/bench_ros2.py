"""The ROS 2 mirror's cost per step (docs/ros2.md, "Cost"), at N = 6 and N = 100 agents.

    .venv/bin/python -m benchmarks.bench_ros2 [--sizes 6,100] [--repeat 30] [--runs --steps 30]

Part 1, offline: real step records of the base scenario (N = 6) and of a 100-agent grid
(``agents.count = 100``, 2.5 m apart), from the centralised simulator; one plain Cyclone DDS
subscriber process (``tests/support/ros2_peers.py sub``) is matched to the mirror's writers on
loopback.  Per step, median over ``--repeat`` steps: what the step's path pays (``put``: the
recorder's sink hands the step to the mirror's queue), what the writer thread pays off that path
(``encode``: the four messages as CDR, ``cdr.step_messages``; ``write``: encode and the four
``DataWriter.write``), and the same four messages built as cyclonedds IDL objects and
serialised by cyclonedds-python (``idl``), the path the mirror does not take.

Part 2, ``--runs``: distributed runs of ``--steps`` steps with and without ``--ros2`` at each
size, interleaved, ``--rounds`` each; the median of ``step_wall_ms`` (metrics.csv) and the
difference, as a share of the step without the mirror.  This is the target's figure (≤ 5 % of
the step at N = 100); on a loaded machine it is noise.  Nothing is asserted.
"""

from __future__ import annotations

import argparse
import csv
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from covtrack.common.centralized import initial_state, simulate_step
from covtrack.common.control.lloyd import Params
from covtrack.common.scenario.schema import load
from covtrack.runtime.ros2.config import localhost_xml
from covtrack.supervisor.output.recorder import metrics_for

ROOT = Path(__file__).resolve().parents[1]
BASE = ROOT / "scenarios" / "base.toml"


def overrides(n: int) -> list[str]:
    return [] if n == 6 else ["agents.positions=[]", f"agents.count={n}",
                              "agents.layout_spacing_m=2.5"]


def records(n: int, count: int):
    sc = load(BASE, overrides(n))
    params, state, out = Params.from_scenario(sc), initial_state(sc), []
    for _ in range(count):
        record, state = simulate_step(sc, params, state)
        out.append((record, metrics_for(params, record)))
    return sc, params, out


def _median_ms(fn, items) -> float:
    times = []
    for item in items:
        t0 = time.perf_counter()
        fn(*item)
        times.append(time.perf_counter() - t0)
    return statistics.median(times) * 1e3


def offline(n: int, repeat: int) -> dict:
    from covtrack.supervisor.ros2 import cdr, content
    from covtrack.supervisor.ros2.mirror import Mirror

    sc, params, steps = records(n, min(repeat, 10))
    items = (steps * (repeat // len(steps) + 1))[:repeat]
    mirror = Mirror(sc)
    mirror.queue.put(None)  # the thread ends: every call below is timed in this one
    mirror.thread.join()
    radius, area = params.sensing_radius, params.area
    row = {"put": _median_ms(lambda r, w: mirror.queue.put((r, w)), items),
           "encode": _median_ms(lambda r, w: cdr.step_messages(r, w, 1.0, radius, area), items),
           "write": _median_ms(mirror.publish, items),
           "idl": _median_ms(lambda r, w: [m.serialize() for _, m in content.step_messages(
               r, w, 1.0, radius, area)], items)}
    points = sum(len(a.get("cell") or []) + 49 for a in steps[-1][0]["agents"])
    return {"n": n, "points": points, **row}


def _run(n: int, steps: int, ros2: bool, out: Path, tag: str) -> float:
    args = [sys.executable, "-m", "covtrack", "run", str(BASE), *sum(
        (["--set", o] for o in [*overrides(n), f"run.steps={steps}"]), []),
        "--out", str(out), "--run-id", tag, "--rerun", "off", "--no-progress",
        *(["--ros2"] if ros2 else [])]
    res = subprocess.run(args, capture_output=True, text=True, timeout=1800, cwd=ROOT,
                         env={**os.environ, "CYCLONEDDS_URI": localhost_xml()})
    if res.returncode != 0:
        raise SystemExit(f"{tag}: {res.stderr.strip().splitlines()[-1:]}")
    with open(out / tag / "metrics.csv", newline="") as f:
        return statistics.median(float(r["step_wall_ms"]) for r in csv.DictReader(f))


def runs(n: int, steps: int, rounds: int, out: Path) -> dict:
    got: dict[bool, list[float]] = {False: [], True: []}
    for k in range(rounds):
        for ros2 in (False, True):
            got[ros2].append(_run(n, steps, ros2, out, f"n{n}-{k}-{int(ros2)}"))
            print(f"  N = {n}, round {k + 1}/{rounds}, ros2 {ros2}: "
                  f"{got[ros2][-1]:.2f} ms/step", file=sys.stderr)
    off, on = statistics.median(got[False]), statistics.median(got[True])
    return {"n": n, "off": off, "on": on, "share": (on - off) / off * 100}


def start_subscriber(folder: Path) -> subprocess.Popen:
    proc = subprocess.Popen([sys.executable, "-m", "tests.support.ros2_peers", "sub",
                             str(folder)], cwd=ROOT, stdout=subprocess.DEVNULL,
                            env={**os.environ, "CYCLONEDDS_URI": localhost_xml()})
    deadline = time.monotonic() + 30
    while not (folder / "ready").exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    return proc


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="6,100", help="agent counts, comma-separated")
    ap.add_argument("--repeat", type=int, default=30, help="steps timed offline per size")
    ap.add_argument("--runs", action="store_true", help="also time runs with and without it")
    ap.add_argument("--steps", type=int, default=30, help="steps of each run (--runs)")
    ap.add_argument("--rounds", type=int, default=3, help="runs of each kind per size (--runs)")
    args = ap.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]
    os.environ.setdefault("CYCLONEDDS_URI", localhost_xml())
    with tempfile.TemporaryDirectory() as tmp:
        sub = start_subscriber(Path(tmp))
        try:
            print("| N | marker points | put µs (step path) | encode ms | encode + write ms "
                  "(writer thread) | IDL objects + serialize ms |\n|---|---|---|---|---|---|")
            for n in sizes:
                print(f"  N = {n}: offline, {args.repeat} steps", file=sys.stderr)
                r = offline(n, args.repeat)
                print(f"| {n} | {r['points']} | {r['put'] * 1e3:.1f} | {r['encode']:.2f} | "
                      f"{r['write']:.2f} | {r['idl']:.2f} |", flush=True)
        finally:
            (Path(tmp) / "stop").write_text("stop")
            sub.wait(timeout=10)
        if args.runs:
            print("\n| N | step ms without | step ms with --ros2 | mirror's share |\n"
                  "|---|---|---|---|")
            for n in sizes:
                r = runs(n, args.steps, args.rounds, Path(tmp))
                print(f"| {n} | {r['off']:.2f} | {r['on']:.2f} | {r['share']:+.1f} % |",
                      flush=True)


if __name__ == "__main__":
    main()
