"""Cost of Rerun logging per step: `RerunSink.log_step` wall time and recording size.

Synthetic steps shaped like the base scenario (agents on a moving lattice, 64-vertex cells,
12 targets, a full MST chain, ~14 metrics), logged to one entity per agent and per target
(`world/agents/<i>`, `world/targets/<t>`, see supervisor/output/rerun_sink.py). Prints, for 6
and 16 agents, the median and p95 of log_step in ms, the median CPU time of the calling thread
(steadier than wall time on a loaded machine; Rerun's batcher thread is not in it), the one-off
close() cost, and the file size per 1000 steps, both with the sink's batching and with one chunk
per step (the worst case: a slow run whose steps are further apart than the batcher's flush
interval).

    .venv/bin/python -m benchmarks.bench_rerun [--steps 300]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
import rerun as rr

from covtrack.supervisor.output.rerun_sink import RerunSink

PARAMS = {"sensing_radius_m": 3.0, "comm_radius_m": 6.0, "method": "boundaries", "area": None}
METRICS = (
    "cost_H",
    "sum_dist_to_center",
    "mean_dist_to_center",
    "targets_covered",
    "connected",
    "mst_length",
    "min_agent_spacing",
    "step_wall_ms",
    "msgs_beacon",
    "msgs_ghs_connect",
    "msgs_ghs_test",
    "msgs_ghs_report",
    "msgs_done",
    "msgs_rect",
)


def synthetic_step(k: int, n_agents: int, n_targets: int = 12, n_vertices: int = 64) -> dict:
    """One steps.jsonl record: a lattice of agents and targets drifting 0.3 m/step in x."""
    rng = np.random.default_rng(k)
    cols = int(np.ceil(np.sqrt(n_agents)))
    agents, theta = [], np.linspace(0.0, 2 * np.pi, n_vertices, endpoint=False)
    for i in range(n_agents):
        p = np.array([0.3 * k + 4.0 * (i % cols), 4.0 * (i // cols)]) + rng.normal(0, 0.1, 2)
        cell = p + 2.5 * np.column_stack([np.cos(theta), np.sin(theta)])
        agents.append(
            {
                "id": i,
                "pos": p.tolist(),
                "centroid": (p + 0.1).tolist(),
                "goal": (p + 0.2).tolist(),
                "voronoi": [],
                "mst": [],
                "boundary": i % 2 == 0,
                "cell": cell.tolist(),
            }
        )
    targets = [
        {"id": j, "pos": [0.3 * k + 2.0 * (j % 4), 2.0 * (j // 4)]} for j in range(n_targets)
    ]
    return {
        "step": k,
        "agents": agents,
        "targets": targets,
        "rect": [0.3 * k - 1, 0.3 * k + 15, -1, 15],
        "mst_edges": [[i, i + 1] for i in range(n_agents - 1)],
    }


def measure(n_agents: int, steps: int, out: Path, batched: bool) -> dict:
    records = [synthetic_step(k, n_agents) for k in range(steps)]
    rows = [{m: float(k + j) for j, m in enumerate(METRICS)} for k in range(steps)]
    per_step = rr.ChunkBatcherConfig(flush_num_rows=1)  # what steps > flush_tick apart give
    sink = RerunSink(PARAMS, path=out, batcher_config=None if batched else per_step)
    times, cpu = [], []
    for rec, row in zip(records, rows, strict=True):
        t0, c0 = time.perf_counter(), time.thread_time()
        sink.log_step(rec, row)
        times.append(time.perf_counter() - t0)
        cpu.append(time.thread_time() - c0)
    t0 = time.perf_counter()
    sink.close()
    close_ms = 1e3 * (time.perf_counter() - t0)
    ms = 1e3 * np.asarray(times[5:])  # the first steps pay one-off static logging
    return {
        "cpu": float(np.median(1e3 * np.asarray(cpu[5:]))),
        "median": float(np.median(ms)),
        "p95": float(np.percentile(ms, 95)),
        "close": close_ms,
        "mb_per_1000": out.stat().st_size / 2**20 * 1000 / steps,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=300)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        print(
            f"{'agents':>6} {'batching':>14} {'median ms':>10} {'p95 ms':>8} "
            f"{'cpu ms':>7} {'close ms':>9} {'MB/1000 steps':>13}"
        )
        for n in (6, 16):
            for batched in (True, False):
                r = measure(n, args.steps, Path(tmp) / f"b{n}{batched}.rrd", batched)
                label = "sink default" if batched else "chunk per step"
                print(
                    f"{n:>6} {label:>14} {r['median']:>10.3f} {r['p95']:>8.3f} "
                    f"{r['cpu']:>7.3f} {r['close']:>9.1f} {r['mb_per_1000']:>13.2f}"
                )


if __name__ == "__main__":
    main()
