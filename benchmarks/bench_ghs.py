"""Benchmark of GHS (common.protocol.ghs) on the in-memory asynchronous network
(tests.support.asyncnet).

Random geometric graphs at the base setup's density (N points uniform in a square of side
3*sqrt(N) m, comm radius r = 2 s = 6 m), every node waking spontaneously, a few seeds per N.
Prints one Markdown table: mean messages by type, total against the GHS bound 5 N log2 N + 2 E,
the longest causal chain of messages, and wall time per run (best of 3 repeats of the same
seeded run, building the nodes included). No assertions.

    .venv/bin/python -m benchmarks.bench_ghs [--seeds 5]
"""

from __future__ import annotations

import argparse
import math
import time
from collections import Counter

import numpy as np

from covtrack.common.geometry.mst import disk_graph
from covtrack.common.protocol.ghs import KINDS, GhsNode
from tests.support.asyncnet import run

COMM_RADIUS_M = 6.0
SIZES = (6, 16, 50, 100, 200)
REPEATS = 3


def one_run(n: int, seed: int) -> dict:
    rng = np.random.default_rng(seed)
    pts = rng.uniform(0.0, 3.0 * math.sqrt(n), size=(n, 2))
    adj = disk_graph({i: (float(x), float(y)) for i, (x, y) in enumerate(pts)}, COMM_RADIUS_M)
    edges = sum(map(len, adj.values())) // 2
    walls = []
    for _ in range(REPEATS):  # same seed, same run: keep the least disturbed wall time
        t0 = time.perf_counter()
        nodes = {i: GhsNode(i, 0, adj[i]) for i in adj}
        trace = run(nodes, seed)
        walls.append(time.perf_counter() - t0)
    wall = min(walls)
    return {"E": edges, "by_type": Counter(trace.sent_by_type), "total": trace.messages,
            "bound": 5 * n * math.log2(n) + 2 * edges, "chain": trace.longest_chain,
            "wall_ms": 1e3 * wall}


def row(n: int, runs: list[dict]) -> list[str]:
    def mean(key: str) -> float:
        return sum(r[key] for r in runs) / len(runs)

    by_type = [sum(r["by_type"][k.__name__] for r in runs) / len(runs) for k in KINDS]
    ratio = max(r["total"] / r["bound"] for r in runs)
    return [str(n), f"{mean('E'):.0f}", *(f"{v:.0f}" for v in by_type), f"{mean('total'):.0f}",
            f"{mean('bound'):.0f}", f"{ratio:.2f}", f"{mean('chain'):.0f}",
            str(max(r["chain"] for r in runs)), f"{mean('wall_ms'):.1f}"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5, help="runs per size (seeds 0..k-1)")
    args = parser.parse_args()
    header = ["N", "E", *(k.__name__ for k in KINDS), "total", "bound", "max total/bound",
              "chain", "max chain", "ms/run"]
    print(f"GHS on random geometric graphs, r = {COMM_RADIUS_M} m, side = 3*sqrt(N) m, "
          f"{args.seeds} seeds per N (means unless marked max)\n")
    print("| " + " | ".join(header) + " |")
    print("|" + "|".join("---:" for _ in header) + "|")
    for n in SIZES:
        runs = [one_run(n, seed) for seed in range(args.seeds)]
        print("| " + " | ".join(row(n, runs)) + " |")


if __name__ == "__main__":
    main()
