"""Cost of the centralised core: one simulate_step, and the importance-function centroid.

Prints Markdown tables (no assertions; docs/performance.md holds a real run):

1. ``common.centralized.simulate_step`` wall time per step (record building included, metrics
   and I/O not) for the fictitious-boundaries strategy: the base scenario, and N = 6, 16, 100,
   1000 agents on a grid 2 m apart (s = 3 m, r = 6 m) with the 3 x 4 target formation beside
   them.  Median and p95 of wall time, and the median thread CPU time (steadier on a loaded
   machine).  Targets: base scenario <= 2 ms/step, N = 1000 <= 40 ms/step.
2. The importance strategy (base scenario, 6 agents, 12 targets): per-step time, and per cell
   the time of ``common.geometry.density.gaussian_moments`` and its centroid error against a
   brute-force fine grid (anti-aliased cell, log-sum-exp density), for several Gauss–Legendre node
   counts. Target: <= 2 ms per cell at 1e-3 m.

3. ``--ab``: the step with the reference cells (tests/support/voronoi_reference.py, the
   implementation before its clipping was optimised) and with the current ones, runs interleaved
   so both see the same machine load; ratios and limited_cell's share of the step CPU time.
   Both run the per-agent step at every N (``centralized.BATCH_MIN`` is lifted: the batch of
   large teams does not call ``limited_cell``).

4. ``--against REV``: the step table of this code and of git revision REV, in alternating
   subprocesses (``benchmarks/core_ab.py``), with the ratios.

    .venv/bin/python -m benchmarks.bench_core [--quick] [--ab | --against REV]
"""

from __future__ import annotations

import argparse
import math
import statistics
import time
from pathlib import Path

import numpy as np

from covtrack.common import centralized
from covtrack.common.centralized import initial_state, simulate_step, target_positions
from covtrack.common.control import lloyd
from covtrack.common.control.lloyd import Params, believed_position, heard_within
from covtrack.common.geometry import voronoi
from covtrack.common.geometry.density import centroid, gaussian_moments
from covtrack.common.geometry.voronoi import limited_cell, outline
from covtrack.common.scenario.schema import Scenario, from_dict, load

ROOT = Path(__file__).resolve().parents[1]
BASE = ROOT / "scenarios" / "base.toml"
IMPORTANCE_AREA = "[-15.0, 35.0, -12.0, 12.0]"


def grid_scenario(n: int, steps: int) -> Scenario:
    """n agents on a near-square grid 2 m apart; the 3 x 4 formation just right of them."""
    cols = math.ceil(math.sqrt(n))
    rows = math.ceil(n / cols)
    return from_dict({
        "run": {"name": f"bench{n}", "steps": steps},
        "agents": {"count": n, "layout_spacing_m": 2.0, "sensing_radius_m": 3.0,
                   "comm_radius_m": 6.0},
        "tracking": {"method": "boundaries"},
        "targets": {
            "formation": {"kind": "grid", "rows": 3, "cols": 4, "spacing_m": 2.0,
                          "center": [2.0 * cols + 4.0, float(rows - 1)]},
            "motion": {"kind": "linear", "velocity_m_per_step": [0.3, 0.0]},
        },
    })


def time_steps(sc: Scenario, steps: int, warmup: int = 1) -> tuple[list[float], list[float]]:
    """Wall and thread-CPU time [ms] of each of ``steps`` steps after ``warmup`` steps."""
    params = Params.from_scenario(sc)
    state = initial_state(sc)
    wall, cpu = [], []
    for k in range(warmup + steps):
        t0, c0 = time.perf_counter(), time.thread_time()
        _, state = simulate_step(sc, params, state)
        if k >= warmup:
            wall.append((time.perf_counter() - t0) * 1e3)
            cpu.append((time.thread_time() - c0) * 1e3)
    return wall, cpu


def p95(xs: list[float]) -> float:
    return float(np.percentile(xs, 95))


def step_runs(quick: bool) -> list[tuple[str, int, list[float], list[float], float | None]]:
    """(case, agents, wall ms, CPU ms, target ms) of every case of the step table."""
    base = load(BASE)
    wall, cpu = time_steps(base, base.run.steps - 1)
    runs = [("base.toml (boundaries)", 6, wall, cpu, 2.0)]
    plan = [(6, 60), (16, 60), (100, 20), (1000, 8)]
    for n, steps in plan:
        steps = max(3, steps // 4) if quick else steps
        wall, cpu = time_steps(grid_scenario(n, steps + 1), steps)
        runs.append(("grid, boundaries", n, wall, cpu, 40.0 if n == 1000 else None))
    return runs


def step_table(quick: bool) -> list[str]:
    rows = ["| case | agents | steps timed | median ms | p95 ms | CPU median ms | target ms |",
            "|---|---:|---:|---:|---:|---:|---:|"]
    return rows + [_row(*run) for run in step_runs(quick)]


def step_json(quick: bool) -> str:
    """The step table's medians as JSON (``--table-json``, for ``core_ab``)."""
    import json

    import covtrack.common

    cases = [{"case": c, "n": n, "wall": statistics.median(w), "cpu": statistics.median(u)}
             for c, n, w, u, _ in step_runs(quick)]
    return json.dumps({"package": covtrack.common.__file__, "cases": cases})


def _row(case, n, wall, cpu, target) -> str:
    t = f"{target:g}" if target else "–"
    return (f"| {case} | {n} | {len(wall)} | {statistics.median(wall):.2f} | {p95(wall):.2f} | "
            f"{statistics.median(cpu):.2f} | {t} |")


# --------------------------------------------------------------------------- importance


def importance_scenario() -> Scenario:
    return load(BASE, ["tracking.method=importance", f"tracking.area={IMPORTANCE_AREA}"])


def grid_reference(cell, targets, sigma2: float, h: float) -> np.ndarray:
    """Brute-force centroid on an h-grid (coarse pass first to find where φ matters)."""
    pts = np.array(outline(cell, arc_step_rad=1e-3))
    box = (pts[:, 0].min(), pts[:, 0].max(), pts[:, 1].min(), pts[:, 1].max())
    x, y, w = _grid(cell, targets, sigma2, box, 0.02)
    keep = w > 1e-16 * w.max()
    box = (x[keep].min() - 0.05, x[keep].max() + 0.05, y[keep].min() - 0.05, y[keep].max() + 0.05)
    x, y, w = _grid(cell, targets, sigma2, box, h)
    return np.array([(w * x).sum(), (w * y).sum()]) / w.sum()


def _grid(cell, targets, sigma2, box, h):
    x, y = np.meshgrid(np.arange(box[0] + h / 2, box[1], h), np.arange(box[2] + h / 2, box[3], h))
    qx, qy = x - cell.center[0], y - cell.center[1]
    sd = np.hypot(qx, qy) - cell.radius
    poly = cell.polygon
    for k in range(len(poly)):
        (ax, ay), (bx, by) = poly[k], poly[(k + 1) % len(poly)]
        ex, ey = bx - ax, by - ay
        sd = np.maximum(sd, (ey * (qx - ax) - ex * (qy - ay)) / math.hypot(ex, ey))
    inside = np.clip(0.5 - sd / h, 0.0, 1.0)
    logphi = np.full(x.shape, -np.inf)
    for ox, oy in targets:
        logphi = np.logaddexp(logphi, -((x - ox) ** 2 + (y - oy) ** 2) / (2 * sigma2))
    return x, y, inside * np.exp(logphi - logphi[inside > 0].max())


def importance_cells(sc: Scenario, every: int):
    """(cell, targets) of every agent at every ``every``-th step of the importance run."""
    params = Params.from_scenario(sc)
    state = initial_state(sc)
    out = []
    for k in range(sc.run.steps):
        if k % every == 0:
            targets = target_positions(sc, k)
            belief = {i: believed_position(p, params, k, i) for i, p in state.positions.items()}
            for i, p in sorted(belief.items()):
                heard = heard_within(p, ((j, q) for j, q in belief.items() if j != i),
                                     params.comm_radius)
                cell = limited_cell(p, params.sensing_radius, heard, params.area,
                                    params.safety_radius)
                out.append((cell, targets))
        _, state = simulate_step(sc, params, state)
    return out, params.sigma2


def importance_tables(quick: bool) -> list[str]:
    sc = importance_scenario()
    wall, cpu = time_steps(sc, sc.run.steps - 1)
    rows = ["| case | agents | targets | steps timed | median ms | p95 ms | CPU median ms |",
            "|---|---:|---:|---:|---:|---:|---:|",
            f"| base.toml, importance | 6 | {sc.n_targets} | {len(wall)} | "
            f"{statistics.median(wall):.2f} | {p95(wall):.2f} | {statistics.median(cpu):.2f} |",
            ""]
    cells, sigma2 = importance_cells(sc, 20 if quick else 6)
    refs = [grid_reference(c, t, sigma2, 0.004) for c, t in cells]
    rows += [f"gaussian_moments per cell ({len(cells)} cells of the importance run, "
             "error = |centroid − grid reference|, grid h = 4 mm):", "",
             "| GL nodes | median µs/cell | p95 µs/cell | max error m | median error m |",
             "|---:|---:|---:|---:|---:|"]
    for nodes in (4, 6, 8, 12):
        times, errs = [], []
        for (cell, targets), ref in zip(cells, refs, strict=True):
            reps = []
            for _ in range(5 if quick else 15):
                t0 = time.perf_counter()
                m = gaussian_moments(cell, targets, sigma2, nodes=nodes)
                reps.append((time.perf_counter() - t0) * 1e6)
            times.append(min(reps))
            errs.append(float(np.hypot(*(np.array(centroid(cell, m)) - ref))))
        mark = " (default)" if nodes == 8 else ""
        rows.append(f"| {nodes}{mark} | {statistics.median(times):.0f} | {p95(times):.0f} | "
                    f"{max(errs):.1e} | {statistics.median(errs):.1e} |")
    return rows


# --------------------------------------------------------------------------- A/B of the cells


def _timed(fn, acc: list[float]):
    def wrapped(*args):
        c0 = time.thread_time()
        out = fn(*args)
        acc.append(time.thread_time() - c0)
        return out
    return wrapped


def _ab_run(sc: Scenario, steps: int, impl) -> tuple[float, float, float]:
    """Median wall, CPU and limited_cell-CPU [ms] per step with ``impl.limited_cell``."""
    acc: list[float] = []
    lloyd.limited_cell = _timed(impl.limited_cell, acc)
    batch_min, centralized.BATCH_MIN = centralized.BATCH_MIN, 10**9  # per-cell code at every N
    try:
        params, state = Params.from_scenario(sc), initial_state(sc)
        _, state = simulate_step(sc, params, state)
        wall, cpu, cells = [], [], []
        for _ in range(steps):
            acc.clear()
            t0, c0 = time.perf_counter(), time.thread_time()
            _, state = simulate_step(sc, params, state)
            wall.append((time.perf_counter() - t0) * 1e3)
            cpu.append((time.thread_time() - c0) * 1e3)
            cells.append(sum(acc) * 1e3)
    finally:
        lloyd.limited_cell = voronoi.limited_cell
        centralized.BATCH_MIN = batch_min
    return statistics.median(wall), statistics.median(cpu), statistics.median(cells)


def ab_table(quick: bool) -> list[str]:
    """Reference (tests/support/voronoi_reference.py) vs current cells, interleaved runs."""
    from tests.support import voronoi_reference

    rows = ["| case | agents | old ms | new ms | new/old | old CPU ms | new CPU ms | new/old CPU "
            "| cells old CPU ms | cells new CPU ms | cells share old→new |",
            "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    cases = [("base.toml", 6, load(BASE), 20)]
    cases += [("grid", n, grid_scenario(n, steps + 2), steps)
              for n, steps in ((6, 20), (16, 20), (100, 5), (1000, 2))]
    for name, n, sc, steps in cases:
        got = {"old": [], "new": []}
        for _ in range(3 if quick else 7):  # alternate, so both see the same machine load
            for label, impl in (("old", voronoi_reference), ("new", voronoi)):
                got[label].append(_ab_run(sc, max(1, steps // 4) if quick else steps, impl))
        (ow, oc, ol), (nw, nc, nl) = (tuple(map(statistics.median, zip(*got[k], strict=True)))
                                      for k in ("old", "new"))
        rows.append(f"| {name} | {n} | {ow:.2f} | {nw:.2f} | {nw / ow:.2f} | {oc:.2f} | "
                    f"{nc:.2f} | {nc / oc:.2f} | {ol:.2f} | {nl:.2f} | "
                    f"{ol / oc:.0%}→{nl / nc:.0%} |")
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer steps and cells (a smoke run)")
    ap.add_argument("--ab", action="store_true",
                    help="only the A/B of limited_cell: reference implementation vs current")
    ap.add_argument("--against", metavar="REV",
                    help="only the step table, A/B against git revision REV (ABBA runs)")
    ap.add_argument("--table-json", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.table_json:
        print(step_json(args.quick))
        return
    if args.against:
        from benchmarks.core_ab import ab_against

        print(f"### simulate_step A/B against {args.against} (medians of 4 runs each, ABBA)\n")
        print("\n".join(ab_against(args.against, args.quick)))
        return
    if args.ab:
        print("### limited_cell A/B (medians of 7 interleaved runs)\n")
        print("\n".join(ab_table(args.quick)))
        return
    print("### simulate_step, fictitious boundaries\n")
    print("\n".join(step_table(args.quick)))
    print("\n### Importance functions\n")
    print("\n".join(importance_tables(args.quick)))


if __name__ == "__main__":
    main()
