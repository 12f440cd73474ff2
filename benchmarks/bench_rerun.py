"""Cost of Rerun logging per step: `RerunSink.log_step` CPU and wall time, and recording size.

Synthetic steps shaped like the base scenario (agents on a moving lattice, 64-vertex cells,
12 targets, a full MST chain, ~14 metrics), logged to one entity per agent and per target
(`world/agents/<i>`, `world/targets/<t>`, see supervisor/output/rerun_sink.py). For 6 and 16
agents, three ways, in one run:

- `columns, 10 s`: the sink as a file run has it (rows buffered, `rr.send_columns` per 64 steps
  or once the oldest waited 10 s, `supervisor/output/rerun_columns.py`);
- `columns, each step`: flushed at every step (a live viewer whose steps come > 0.1 s apart:
  one row per entity, so `rr.log` row by row);
- `rr.log per row`: the same rows, one `rr.log` each at its step (how the sink logged before).

Printed: the mean CPU time of the calling thread per step, flushes and `close()` included (on a
machine whose cores the robots keep busy, this is what a step pays; Rerun's own threads are not
in it), the median and p95 wall time of `log_step`, `close()`, and the file size per 1000 steps.

    .venv/bin/python -m benchmarks.bench_rerun [--steps 300]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from covtrack.supervisor.output.rerun_columns import batches_of, log_rows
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


class PerRow(RerunSink):
    """The sink logging each row with its own `rr.log` call at its step (the reference)."""

    def _at(self, path: str, *items) -> None:
        log_rows(self._rec, path, [(self._step, batches_of(items))])


WAYS = {"columns, 10 s": (RerunSink, None), "columns, each step": (RerunSink, 0.0),
        "rr.log per row": (PerRow, None)}


def measure(n_agents: int, steps: int, out: Path, way: str) -> dict:
    records = [synthetic_step(k, n_agents) for k in range(steps)]
    rows = [{m: float(k + j) for j, m in enumerate(METRICS)} for k in range(steps)]
    kind, flush_s = WAYS[way]
    sink = kind(PARAMS, path=out, flush_s=flush_s)
    times = []
    c_start = time.thread_time()
    for rec, row in zip(records, rows, strict=True):
        t0 = time.perf_counter()
        sink.log_step(rec, row)
        times.append(time.perf_counter() - t0)
    t0 = time.perf_counter()
    sink.close()
    close_ms = 1e3 * (time.perf_counter() - t0)
    ms = 1e3 * np.asarray(times[5:])  # the first steps pay one-off static logging
    return {
        "cpu": 1e3 * (time.thread_time() - c_start) / steps,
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
        print(f"{'agents':>6} {'way':>18} {'CPU ms/step':>11} {'median ms':>10} {'p95 ms':>8} "
              f"{'close ms':>9} {'MB/1000 steps':>13}")
        for n in (6, 16):
            for way in WAYS:
                r = measure(n, args.steps, Path(tmp) / f"b{n}{len(way)}.rrd", way)
                print(f"{n:>6} {way:>18} {r['cpu']:>11.3f} {r['median']:>10.3f} "
                      f"{r['p95']:>8.3f} {r['close']:>9.1f} {r['mb_per_1000']:>13.2f}")

if __name__ == "__main__":
    main()
