"""Benchmark of GHS (common.protocol.ghs) on the full r-disk graph against GHS on its relative
neighbourhood graph (common.protocol.ghs_rng), without and with every node told the node count
(``rng+count``: the early halt, what the agents of the service model run), on the in-memory
asynchronous network (tests.support.asyncnet); no Zenoh.

Point sets: ``block`` (default) is the swarm benchmark's square block of agents 2.5 m apart
(ceil(sqrt(N)) columns), ``uniform`` is N points uniform in a square of side 3*sqrt(N) m; the
comm radius is r = 2 s = 6 m.  Every node wakes spontaneously; one seeded schedule per seed.
Prints one Markdown table: per N and graph, the links E, the GHS messages of one step, the
envelopes they travel in (``ghs.frames``: one per peer and moment), the bound 5 N log2 N + 2 E
of the *full* disk graph and the messages' share of it, the longest causal chain of messages
(hops), the longest chain behind the moment each node's tree links were settled (``chain to
settled``: what the step waits for; the rest is the final Reports), and the wall time per run
(best of 3 repeats of the same seeded run, building the nodes and pruning included).  No
assertions.

    .venv/bin/python -m benchmarks.bench_ghs [--seeds 5] [--points block|uniform]
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from covtrack.common.geometry.mst import disk_graph
from covtrack.common.protocol.ghs import GhsNode, Outgoing, frames
from covtrack.common.protocol.ghs_rng import rng_links
from tests.support.asyncnet import run

COMM_RADIUS_M = 6.0
SPACING_M = 2.5
SIZES = (6, 16, 50, 100, 200)
REPEATS = 3


def points(kind: str, n: int) -> dict[int, tuple[float, float]]:
    if kind == "block":
        cols = math.ceil(math.sqrt(n))
        return {a: (SPACING_M * (a % cols), SPACING_M * (a // cols)) for a in range(n)}
    rng = np.random.default_rng(n)
    return {a: (float(x), float(y)) for a, (x, y) in
            enumerate(rng.uniform(0.0, 3.0 * math.sqrt(n), size=(n, 2)))}


class Counted:
    """A GhsNode that also counts the envelopes its outputs travel in (``ghs.frames``), and
    keeps a Lamport clock of hops (messages travel as (depth, message)): ``settled_at`` is the
    longest causal chain behind the moment its tree links were settled (what its Done waits
    for, ``GhsNode.settled``)."""

    def __init__(self, node: GhsNode, tally: list[int]) -> None:
        self.node, self.tally, self.clock, self.settled_at = node, tally, 0, None

    def start(self):
        return self._count(self.node.start())

    def handle(self, src, stamped):
        depth, msg = stamped
        self.clock = max(self.clock, depth)
        return self._count(self.node.handle(src, msg))

    def _count(self, outs):
        self.tally[0] += len(frames(outs))
        if self.settled_at is None and self.node.settled:
            self.settled_at = self.clock
        return [Outgoing(o.dst, (self.clock + 1, o.msg)) for o in outs]


def build(pts, full, graph: str) -> dict:
    if graph == "full":
        return full  # "rng" and "rng+count" (every node told N, the early halt) run the RNG
    return {i: rng_links(full[i], {j: pts[j] for j in full[i]}) for i in full}


def one_run(pts, full, graph: str, seed: int) -> dict:
    walls = []
    for _ in range(REPEATS):  # same seed, same run: keep the least disturbed wall time
        t0 = time.perf_counter()
        adj, tally = build(pts, full, graph), [0]
        total = len(adj) if graph == "rng+count" else None
        nodes = {i: Counted(GhsNode(i, 0, adj[i], total), tally) for i in adj}
        trace = run(nodes, seed)
        walls.append(time.perf_counter() - t0)
    return {"E": sum(map(len, adj.values())) // 2, "msgs": trace.messages, "frames": tally[0],
            "chain": trace.longest_chain, "wall_ms": 1e3 * min(walls),
            "settled": max(nd.settled_at for nd in nodes.values()),
            "tree": sorted((i, j) for i, nd in nodes.items() for j in nd.node.tree_neighbours)}


def row(n: int, graph: str, runs: list[dict], bound: float) -> list[str]:
    def mean(key: str) -> float:
        return sum(r[key] for r in runs) / len(runs)

    return [str(n), graph, f"{mean('E'):.0f}", f"{mean('msgs'):.0f}", f"{mean('frames'):.0f}",
            f"{bound:.0f}", f"{max(r['msgs'] for r in runs) / bound:.2f}", f"{mean('chain'):.0f}",
            str(max(r["chain"] for r in runs)), f"{mean('settled'):.0f}",
            f"{mean('wall_ms'):.1f}"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5, help="schedules per size (seeds 0..k-1)")
    parser.add_argument("--points", choices=("block", "uniform"), default="block")
    args = parser.parse_args()
    header = ["N", "graph", "E", "messages", "envelopes", "bound (full)", "max msgs/bound",
              "chain", "max chain", "chain to settled", "ms/run"]
    print(f"GHS per step, {args.points} points, r = {COMM_RADIUS_M} m, {args.seeds} schedules "
          f"per N (means unless marked max)\n")
    print("| " + " | ".join(header) + " |")
    print("|" + "|".join("---:" if h != "graph" else "---" for h in header) + "|")
    for n in SIZES:
        pts = points(args.points, n)
        full = disk_graph(pts, COMM_RADIUS_M)
        edges = sum(map(len, full.values())) // 2
        bound = 5 * n * math.log2(n) + 2 * edges
        runs = {"full": [], "rng": [], "rng+count": []}
        for seed in range(args.seeds):  # A/B interleaved: both graphs see the same load
            for graph in runs:
                runs[graph].append(one_run(pts, full, graph, seed))
        for graph, rs in runs.items():
            print("| " + " | ".join(row(n, graph, rs, bound)) + " |")
        if len({tuple(r["tree"]) for rs in runs.values() for r in rs}) != 1:
            print(f"| {n} | TREES DIFFER | | | | | | | | | |")

if __name__ == "__main__":
    main()
