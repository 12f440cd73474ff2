"""Distributed vs centralised step time, start-up, messages per step and RSS per process.

    .venv/bin/python -m benchmarks.bench_distributed [--quick]

For the base scenario (60 steps) and N = 16 and N = 50 agents (boundaries, a 3 x 4 formation),
each run both as real processes over Zenoh (router, supervisor, one process per agent and per
target) and in the centralised simulator.  Every distributed case runs twice, in the default
mode and with ``--low-latency`` (a PM QoS CPU latency request, ``runtime.lowlatency``) when
this machine allows it; the base scenario runs ``--repeat`` times in each mode, alternating, and
the table gives the median and the range of the run medians.  Step times exclude step 0
(start-up).  Prints Markdown tables; numbers depend on the machine's load, so compare the
ratios of one run.

``--ab`` measures the radio medium instead (docs/performance.md, "Benchmarks"):
each case runs ``--repeat`` times in ABBA order with every agent linked to every other (A:
N (N - 1) beacons, the receiver drops those beyond r) and with the medium's k-d tree links
(B), default mode only; it prints the ms/step and the AgentPos frames per step of both,
with the ordered pairs within r counted by brute force.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

from covtrack.common.control.lloyd import Params
from covtrack.common.protocol import barrier
from covtrack.common.scenario.schema import from_dict, load
from covtrack.runtime.lowlatency import unavailable_reason
from covtrack.supervisor.output.compare import compare_runs
from covtrack.supervisor.output.rundir import read_metrics, read_steps
from covtrack.supervisor.run import launch
from covtrack.supervisor.run.central import run_centralized
from covtrack.supervisor.run.distributed import Timeouts
from tests.support.hooks import during_steps
from tests.support.system import beacon_pairs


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


def distributed(sc, tmp: Path, low_latency: bool) -> dict:
    """One distributed run: its step times, start-up, messages per step and RSS."""
    run_id = f"bench-{sc.run.name}-{int(time.time() * 1000) % 10**8}"
    samples: list[list[float]] = []

    def during(k: int, _run) -> None:
        if k == 2:
            samples.append(rss_mb(run_id))

    out = tmp / f"d-{low_latency}-{run_id}"
    with during_steps(during):
        summary = launch.run_distributed(sc, out, run_id, rerun="off", progress=False,
                                         timeouts=Timeouts(step_s=120), low_latency=low_latency)
    rows = read_metrics(out)
    ms = [r["step_wall_ms"] for r in rows[1:]]
    kinds = [k for k in rows[0] if k.startswith("msgs_") and rows[0][k] >= 0]
    return {"out": out, "outcome": summary["outcome"], "med": statistics.median(ms),
            "p95": _p95(ms), "startup": summary["startup_s"],
            "msgs": {k[5:]: statistics.mean(r[k] for r in rows) for k in kinds},
            "rss": samples[0] if samples else []}


def measure(sc, tmp: Path, repeat: int, modes: list[bool]) -> dict:
    runs: dict[bool, list[dict]] = {mode: [] for mode in modes}
    for i in range(repeat):
        for mode in modes:
            print(f"  {'low-latency' if mode else 'default'} run {i + 1}/{repeat}", flush=True)
            runs[mode].append(distributed(sc, tmp, mode))
    run_centralized(sc, tmp / "c", rerun="off", progress=False)
    cms = [r["step_wall_ms"] for r in read_metrics(tmp / "c")[1:]]
    first = runs[False][0]
    return {"name": sc.run.name, "n": sc.n_agents, "m": sc.n_targets, "steps": sc.run.steps,
            "runs": runs, "c_med": statistics.median(cms), "c_p95": _p95(cms),
            "equal": all(compare_runs(r["out"], tmp / "c") == [] for rs in runs.values()
                         for r in rs),
            "outcome": ", ".join(sorted({r["outcome"] for rs in runs.values() for r in rs})),
            "startup": first["startup"], "msgs": first["msgs"], "rss": first["rss"]}


def _summary(runs: list[dict]) -> str:
    meds = [r["med"] for r in runs]
    text = f"{statistics.median(meds):.1f} / {statistics.median(r['p95'] for r in runs):.1f}"
    return text + (f" ({min(meds):.1f}–{max(meds):.1f})" if len(runs) > 1 else "")


def _p95(xs: list[float]) -> float:
    return sorted(xs)[min(len(xs) - 1, int(0.95 * len(xs)))]


def _everyone(positions, params, step):
    """Variant A of ``--ab``: every agent linked with every other live agent."""
    return {i: tuple(j for j in sorted(positions) if j != i) for i in positions}


def ab_case(sc, tmp: Path, repeat: int) -> dict:
    """Before (everyone linked) and after (the medium's links), alternating ``repeat`` times."""
    runs: dict[str, list[dict]] = {"before": [], "after": []}
    real = barrier.in_range
    order = (("before", _everyone), ("after", real))
    for i in range(repeat):  # ABBA: neither variant always runs first
        for name, medium in order if i % 2 == 0 else order[::-1]:
            print(f"  {name} run {i + 1}/{repeat}", flush=True)
            barrier.in_range = medium
            try:
                runs[name].append(distributed(sc, tmp, False))
            finally:
                barrier.in_range = real
    par = Params.from_scenario(sc)
    pairs = [beacon_pairs(rec, par) for rec in read_steps(runs["after"][0]["out"])]
    run_centralized(sc, tmp / "c", rerun="off", progress=False)
    equal = all(compare_runs(r["out"], tmp / "c") == [] for rs in runs.values() for r in rs)
    return {"name": sc.run.name, "n": sc.n_agents, "runs": runs, "equal": equal,
            "pairs": statistics.mean(pairs)}


def ab_main(args) -> None:
    base = load("scenarios/base.toml")
    cases = [dataclasses.replace(base, run=dataclasses.replace(base.run, steps=30)),
             crowd(16, 20), crowd(50, 10)]
    rows = []
    for sc in cases:
        with tempfile.TemporaryDirectory() as tmp:
            print(f"running {sc.run.name}: {sc.n_agents} agents ...", flush=True)
            rows.append(ab_case(sc, Path(tmp), args.repeat))
    print("\n| scenario | agents | = centralised | ms/step before | ms/step after | after / before "
          "| AgentPos/step before | AgentPos/step after | pairs within r/step |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        b, a = r["runs"]["before"], r["runs"]["after"]
        ratio = statistics.median(x["med"] for x in a) / statistics.median(x["med"] for x in b)
        print(f"| {r['name']} | {r['n']} | {'yes' if r['equal'] else 'NO'} | {_summary(b)} | "
              f"{_summary(a)} | {ratio:.2f} | {b[0]['msgs']['AgentPos']:.0f} | "
              f"{a[0]['msgs']['AgentPos']:.1f} | {r['pairs']:.1f} |")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="fewer steps, one run per mode")
    ap.add_argument("--repeat", type=int, default=3, help="runs of the base scenario per mode")
    ap.add_argument("--ab", action="store_true", help="the radio medium: before / after")
    args = ap.parse_args()
    if args.ab:
        return ab_main(args)
    why_not = unavailable_reason()
    modes = [False] if why_not else [False, True]
    if why_not:
        print(f"low-latency mode not measured: {why_not}")
    base = load("scenarios/base.toml")
    cases = [(base if not args.quick else dataclasses.replace(
        base, run=dataclasses.replace(base.run, steps=20)), 1 if args.quick else args.repeat),
             (crowd(16, 20 if not args.quick else 8), 1),
             (crowd(50, 10 if not args.quick else 4), 1)]
    rows = []
    for sc, repeat in cases:
        with tempfile.TemporaryDirectory() as tmp:
            print(f"running {sc.run.name}: {sc.n_agents} agents, {sc.n_targets} targets, "
                  f"{sc.run.steps} steps ...", flush=True)
            rows.append(measure(sc, Path(tmp), repeat, modes))
    ll = "--low-latency" if True in modes else "--low-latency (not available)"
    print("\n| scenario | agents | processes | outcome | = centralised | distributed median / p95 "
          f"ms/step, default | distributed, {ll} | centralised median / p95 ms/step | ratio "
          "(default, low-latency) | start-up s | RSS per process MB (median, max) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        rss = r["rss"]
        rss_txt = f"{statistics.median(rss):.0f}, {max(rss):.0f}" if rss else "n/a"
        dflt, low = r["runs"][False], r["runs"].get(True)
        ratio = f"{statistics.median(x['med'] for x in dflt) / r['c_med']:.0f}x"
        if low:
            ratio += f", {statistics.median(x['med'] for x in low) / r['c_med']:.0f}x"
        print(f"| {r['name']} | {r['n']} | {r['n'] + r['m'] + 2} | {r['outcome']} | "
              f"{'yes' if r['equal'] else 'NO'} | {_summary(dflt)} | "
              f"{_summary(low) if low else 'n/a'} | {r['c_med']:.2f} / {r['c_p95']:.2f} | "
              f"{ratio} | {r['startup']:.2f} | {rss_txt} |")
    print("\nMessages per step (mean), by kind:\n")
    kinds = sorted({k for r in rows for k in r["msgs"]})
    print("| scenario | " + " | ".join(kinds) + " |")
    print("|---|" + "---|" * len(kinds))
    for r in rows:
        print(f"| {r['name']} | " + " | ".join(f"{r['msgs'].get(k, 0):.0f}" for k in kinds) + " |")


if __name__ == "__main__":
    main()
