"""Distributed vs centralised step time, start-up, messages per step and RSS per process.

    .venv/bin/python benchmarks/bench_distributed.py [--quick]

For the base scenario (60 steps) and N = 16 and N = 50 agents (boundaries, a 3 x 4 formation),
each run both as real processes over Zenoh (router, supervisor, one process per agent and per
target) and in the centralised simulator.  Step times exclude step 0 (start-up).  Prints a
Markdown table; numbers depend on the machine's load, so compare the ratios of one run.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

from common.scenario import from_dict, load
from supervisor import launch
from supervisor.central import run_centralized
from supervisor.compare import compare_runs
from supervisor.distributed import Timeouts
from supervisor.rundir import read_metrics


def crowd(n: int, steps: int):
    return from_dict({"run": {"name": f"n{n}", "steps": steps},
                      "agents": {"count": n, "layout_spacing_m": 2.5,
                                 "layout_origin": [-6.0 - 2.5 * (int(n ** 0.5) + 1), -5.0]},
                      "targets": {"formation": {"kind": "grid", "rows": 3, "cols": 4,
                                                "spacing_m": 2.0},
                                  "motion": {"kind": "linear",
                                             "velocity_m_per_step": [0.3, 0.0]}}})


def rss_mb(run_id: str) -> list[float]:
    out = subprocess.run(["pgrep", "-f", run_id], capture_output=True, text=True).stdout
    sizes = []
    for pid in out.split():
        try:
            for line in Path(f"/proc/{pid}/status").read_text().splitlines():
                if line.startswith("VmRSS:"):
                    sizes.append(int(line.split()[1]) / 1024)
        except OSError:
            pass
    return sizes


def measure(sc, tmp: Path) -> dict:
    run_id = f"bench-{sc.run.name}-{int(time.time() * 1000) % 10**8}"
    samples: list[list[float]] = []
    real_hooks = launch.Launch.hooks

    def hooks(self):
        h = real_hooks(self)

        def during(k):
            if k == 2:
                samples.append(rss_mb(run_id))
            h.during_step(k)

        return dataclasses.replace(h, during_step=during)

    launch.Launch.hooks = hooks
    try:
        t0 = time.perf_counter()
        summary = launch.run_distributed(sc, tmp / "d", run_id, rerun="off", progress=False,
                                         timeouts=Timeouts(step_s=120))
        total = time.perf_counter() - t0
    finally:
        launch.Launch.hooks = real_hooks
    t1 = time.perf_counter()
    run_centralized(sc, tmp / "c", rerun="off", progress=False)
    central_total = time.perf_counter() - t1
    drows, crows = read_metrics(tmp / "d"), read_metrics(tmp / "c")
    dms = [r["step_wall_ms"] for r in drows[1:]]
    cms = [r["step_wall_ms"] for r in crows[1:]]
    kinds = [k for k in drows[0] if k.startswith("msgs_") and drows[0][k] >= 0]
    per_step = {k[5:]: statistics.mean(r[k] for r in drows) for k in kinds}
    return {"name": sc.run.name, "n": sc.n_agents, "m": sc.n_targets, "steps": sc.run.steps,
            "outcome": summary["outcome"], "equal": compare_runs(tmp / "d", tmp / "c") == [],
            "d_med": statistics.median(dms), "d_p95": _p95(dms),
            "c_med": statistics.median(cms), "c_p95": _p95(cms),
            "startup": summary["startup_s"], "total": total, "central_total": central_total,
            "msgs": per_step, "rss": samples[0] if samples else []}


def _p95(xs: list[float]) -> float:
    return sorted(xs)[min(len(xs) - 1, int(0.95 * len(xs)))]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="fewer steps")
    args = ap.parse_args()
    base = load("scenarios/base.toml")
    cases = [base if not args.quick else dataclasses.replace(
        base, run=dataclasses.replace(base.run, steps=20)),
             crowd(16, 20 if not args.quick else 8), crowd(50, 10 if not args.quick else 4)]
    rows = []
    for sc in cases:
        with tempfile.TemporaryDirectory() as tmp:
            print(f"running {sc.run.name}: {sc.n_agents} agents, {sc.n_targets} targets, "
                  f"{sc.run.steps} steps ...", flush=True)
            rows.append(measure(sc, Path(tmp)))
    print("\n| scenario | agents | processes | outcome | = centralised | distributed median / p95 "
          "ms/step | centralised median / p95 ms/step | ratio | start-up s | RSS per process MB "
          "(median, max) |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        rss = r["rss"]
        rss_txt = f"{statistics.median(rss):.0f}, {max(rss):.0f}" if rss else "n/a"
        print(f"| {r['name']} | {r['n']} | {r['n'] + r['m'] + 2} | {r['outcome']} | "
              f"{'yes' if r['equal'] else 'NO'} | {r['d_med']:.1f} / {r['d_p95']:.1f} | "
              f"{r['c_med']:.2f} / {r['c_p95']:.2f} | {r['d_med'] / r['c_med']:.0f}x | "
              f"{r['startup']:.2f} | {rss_txt} |")
    print("\nMessages per step (mean), by kind:\n")
    kinds = sorted({k for r in rows for k in r["msgs"]})
    print("| scenario | " + " | ".join(kinds) + " |")
    print("|---|" + "---|" * len(kinds))
    for r in rows:
        print(f"| {r['name']} | " + " | ".join(f"{r['msgs'].get(k, 0):.0f}" for k in kinds) + " |")


if __name__ == "__main__":
    main()
