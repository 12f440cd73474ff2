"""What the network information model costs: messages, hops and time per step vs the service.

    .venv/bin/python -m benchmarks.bench_information [--quick] [--sizes 6,16,50,100]

For N = 6 (the base scenario) and N = 16, 50, 100 (a square block of agents 2.5 m apart behind
the 3 x 4 formation, ``bench_distributed.crowd``), each size runs as real processes over Zenoh in
both models, service first for odd sizes and network first for even ones, and the network run
is compared with its centralised run (``covtrack compare``'s rules).  Per step (step 0, the
start-up, excluded from the times): the median ``step_wall_ms``, every data message sent, the
``Info`` parts of the saturation, the ``TargetPos`` and ``Rect`` messages, the depth of the
step's tree (its radius: links from its centre to its farthest agent) and the hops of the
saturation's critical path, which is the diameter of the step's tree plus one (the up wave
meets at the tree's centre and the down wave goes back out) — taken from the recorded
``mst_edges`` — and the 1-minute load average when the run ended.  Prints a Markdown table;
compare the ratios of one run.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import statistics
import tempfile
import time
from pathlib import Path

import networkx as nx

from benchmarks.bench_distributed import crowd
from covtrack.common.scenario.schema import load
from covtrack.supervisor.output.compare import compare_runs
from covtrack.supervisor.output.rundir import read_metrics, read_steps
from covtrack.supervisor.run import launch
from covtrack.supervisor.run.central import run_centralized
from covtrack.supervisor.run.distributed import Timeouts


def scenario(n: int, steps: int, information: str):
    sc = load("scenarios/base.toml", [f"run.steps={steps}"]) if n == 6 else crowd(n, steps)
    return dataclasses.replace(sc, tracking=dataclasses.replace(sc.tracking,
                                                                information=information))


def tree_hops(record: dict) -> tuple[int, int]:
    """(depth, hops) of the step's deepest tree: its radius in links (the depth from its
    centre, as a rooted convergecast would see it) and its diameter plus one (the saturation's
    critical path: the up wave meets at the centre, the down wave goes back out)."""
    g = nx.Graph(record["mst_edges"])
    g.add_nodes_from(a["id"] for a in record["agents"])
    trees = [g.subgraph(c) for c in nx.connected_components(g)]
    return max(nx.radius(t) for t in trees), max(nx.diameter(t) for t in trees) + 1


def measure(sc, out: Path) -> dict:
    t0 = time.perf_counter()
    summary = launch.run_distributed(sc, out, out.name, rerun="off", progress=False,
                                     timeouts=Timeouts(startup_s=180.0, step_s=120.0))
    wall = time.perf_counter() - t0
    if summary["outcome"] != "completed":
        raise SystemExit(f"{out.name}: {summary['outcome']}: {summary.get('error')}")
    rows, recs = read_metrics(out)[1:], read_steps(out)[1:]
    per_step = {k: statistics.mean(r[k] for r in rows) for k in rows[0] if k.startswith("msgs_")
                and k[5:6].isupper()}
    return {"ms": statistics.median(r["step_wall_ms"] for r in rows), "wall_s": wall,
            "msgs": sum(per_step.values()), "info": per_step.get("msgs_Info", 0.0),
            "tpos": per_step["msgs_TargetPos"], "rect": per_step["msgs_Rect"],
            "depth": max(tree_hops(r)[0] for r in recs),
            "hops": max(tree_hops(r)[1] for r in recs), "load": os.getloadavg()[0]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="4 steps per run, N = 6 and 16 only")
    ap.add_argument("--sizes", default="6,16,50,100", metavar="N,N", help="team sizes")
    args = ap.parse_args()
    sizes = [6, 16] if args.quick else [int(n) for n in args.sizes.split(",")]
    print("| N | model | ms/step | msgs/step | Info/step | TargetPos/step | Rect/step "
          "| tree depth | saturation hops | network/service ms | equal to centralised | load |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for n in sizes:
            steps = 4 if args.quick else (6 if n >= 100 else 10)
            got, order = {}, ("service", "network") if n % 2 else ("network", "service")
            for model in order:
                got[model] = measure(scenario(n, steps, model), Path(tmp) / f"{model}{n}")
            net = scenario(n, steps, "network")
            run_centralized(net, Path(tmp) / f"central{n}", rerun="off", progress=False)
            equal = compare_runs(Path(tmp) / f"network{n}", Path(tmp) / f"central{n}") == []
            for model in ("service", "network"):
                g = got[model]
                ratio = f"{got['network']['ms'] / got['service']['ms']:.2f}" \
                    if model == "network" else ""
                net = model == "network"
                print(f"| {n} | {model} | {g['ms']:.1f} | {g['msgs']:.0f} | {g['info']:.0f} | "
                      f"{g['tpos']:.0f} | {g['rect']:.0f} | {g['depth'] if net else ''} | "
                      f"{g['hops'] if net else ''} | {ratio} | {equal if net else ''} | "
                      f"{g['load']:.1f} |", flush=True)


if __name__ == "__main__":
    main()
