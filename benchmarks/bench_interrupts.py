"""How long a Ctrl-C takes to stop a distributed run, wherever it lands.

    .venv/bin/python -m benchmarks.bench_interrupts [--repeat 3]

Starts ``python -m covtrack run scenarios/base.toml`` (500 steps, ``--rerun off``) and sends it
one SIGINT at each point of ``POINTS``: a delay after covtrack's imports began (Zenoh's library
is mapped into the process), or once N steps are recorded. ``--repeat`` rounds go over every
point in turn. Prints, per point, the seconds from the signal to the exit (each run, and the
median), the exit status, and how long the last child outlived the command (the children are
watched by pid, as ``tests/support/procs.py`` does). Then the distribution over all runs. The
numbers depend on the machine's load (printed): compare within one table.
"""

from __future__ import annotations

import argparse
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from tests.support.procs import ProcessWatch, default_sigint, importing_zenoh, steps_written

ROOT = Path(__file__).resolve().parents[1]
POINTS = ("0.0s", "0.4s", "0.8s", "1.2s", "1.7s", "2.4s", "step1", "step6")




def _due(point: str, run: Path, since: float) -> bool:
    if point.endswith("s"):
        return time.monotonic() - since >= float(point[:-1])
    return steps_written(run) >= int(point[4:])


def one(point: str, out: Path) -> tuple[float, float, int]:
    """(signal to exit s, signal to the last child gone s, exit status) of one run."""
    run_id = f"bench{os.getpid()}x{time.monotonic_ns()}"
    cmd = [sys.executable, "-m", "covtrack", "run", "scenarios/base.toml", "--set",
           "run.steps=500", "--out", str(out), "--run-id", run_id, "--rerun", "off",
           "--no-progress"]
    with ProcessWatch(interval=0.02) as procs:
        p = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL,
                             stderr=subprocess.DEVNULL, preexec_fn=default_sigint)
        while not importing_zenoh(p.pid) and p.poll() is None:
            time.sleep(0.002)
        since = time.monotonic()
        while not _due(point, out / run_id, since) and p.poll() is None:
            time.sleep(0.005)
        sent = time.monotonic()
        p.send_signal(signal.SIGINT)
        p.wait(timeout=60)
        exited = time.monotonic() - sent
        while procs.alive() and time.monotonic() - sent < 30:
            time.sleep(0.01)
        gone = time.monotonic() - sent
        procs.kill_survivors()
    return exited, gone, p.returncode


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    print(f"load average at start: {os.getloadavg()[0]:.1f} (2-core machine shared)")
    results: dict[str, list[tuple[float, float, int]]] = {p: [] for p in POINTS}
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(args.repeat):
            for point in POINTS:
                results[point].append(one(point, Path(tmp)))
    print("| point | signal → exit s (each) | median | exit | last child gone s (max) |")
    print("|---|---|---|---|---|")
    for point, rows in results.items():
        each = " ".join(f"{r[0]:.3f}" for r in rows)
        codes = sorted({r[2] for r in rows})
        print(f"| {point} | {each} | {statistics.median(r[0] for r in rows):.3f} | {codes} | "
              f"{max(r[1] for r in rows):.3f} |")
    every = sorted(r[0] for rows in results.values() for r in rows)
    q = statistics.quantiles(every, n=10) if len(every) > 1 else every
    print(f"all {len(every)} runs: min {every[0]:.3f} s, median {statistics.median(every):.3f} s,"
          f" p90 {q[-1]:.3f} s, max {every[-1]:.3f} s")
    print(f"load average at end: {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
