"""The best-effort study (docs/robustness.md): what the paper's connectivity guarantee becomes
when robots act on what they actually received.

    .venv/bin/python -m benchmarks.study_besteffort [--steps 60] [--seeds 5] [--out docs/figures]
    .venv/bin/python -m benchmarks.study_besteffort --sweeps runs/sweeps   # from the sweeps

Three grids, centralised (a distributed best-effort run equals its centralised run:
tests/test_besteffort*.py), each over ``faults.max_age_steps`` in {0, 1, 3} and ``faults.seed``
in 0 ... seeds-1:

- ``besteffort``: the base experiment (6 agents, fictitious boundaries, 3 x 4 targets at
  0.3 m/step, 60 steps), the loss of every link in 0 ... 0.5 (``scenarios/sweeps/besteffort.toml``);
- ``besteffort_deadline``: the same, no loss, a latency of 5 ms + jitter U[0, 10] ms against a
  deadline of 6 ... 15 ms (``scenarios/sweeps/besteffort_deadline.toml``);
- ``besteffort_separating``: two targets flying apart, importance functions, 80 steps (the
  team stretched to the limit of its tree), the loss in 0 ... 0.5
  (``scenarios/sweeps/besteffort_separating.toml``).

Per run, from its per-step ``metrics.csv`` columns:

- ``split``: steps whose kept tree is not one tree (``tree_components`` > 1): nothing holds the
  parts together for that step;
- ``disconnected``: steps whose true r-disk graph (true positions) is not connected
  (``connected`` false): the paper's guarantee broken;
- ``broken``: steps whose kept tree has a link longer than r between true positions
  (``max_tree_link_ratio`` > 1);
- ``covered``: mean ``targets_covered`` over the last 30 steps;
- ``divergence``: mean over steps of ``divergence_m`` (the mean over agents of
  |p_i(k) best effort - p_i(k) reliable|) [m].

By default the script simulates the grids itself (the centralised step function, ~1 min on 2
cores); with ``--sweeps DIR`` it reads ``DIR/<grid>/sweep_steps.csv`` written by
``covtrack sweep <grid>`` (the same numbers: tests/test_besteffort_study.py).  Prints one table
row per grid point with mean ± sample sd over the seeds and writes ``<grid>.png``
(study_besteffort_figures.py).
"""

from __future__ import annotations

import argparse
import csv
import math
from collections import defaultdict
from pathlib import Path

import numpy as np

from covtrack.common.centralized import initial_state, simulate_step
from covtrack.common.control.lloyd import Params
from covtrack.common.metrics import (
    View,
    connected,
    max_tree_link_ratio,
    targets_covered,
    tree_components,
)
from covtrack.common.scenario.schema import load

LOSSES = (0.0, 0.1, 0.2, 0.3, 0.4, 0.5)
AGES = (0, 1, 3)
DEADLINES = (6.0, 8.0, 10.0, 12.0, 15.0)
BEST_EFFORT = 'faults.delivery="best-effort"'
DEADLINE_SET = (BEST_EFFORT, "faults.latency_ms=5.0", "faults.jitter_ms=10.0")
MEASURES = ("split", "disconnected", "broken", "covered", "divergence")
COLUMNS = ("connected", "targets_covered", "max_tree_link_ratio", "tree_components",
           "divergence_m")
GRIDS = {  # name: (scenario, varied key, its values, --set items)
    "besteffort": ("base", "faults.loss", LOSSES, (BEST_EFFORT,)),
    "besteffort_deadline": ("base", "faults.deadline_ms", DEADLINES, DEADLINE_SET),
    "besteffort_separating": ("separating", "faults.loss", LOSSES, (BEST_EFFORT,)),
}


def rows_of_run(scenario: str, overrides: list[str], steps: int | None,
                ref: np.ndarray | None) -> list[dict]:
    """The per-step metrics of one centralised run, as ``metrics.csv`` names them."""
    sc = load(f"scenarios/{scenario}.toml", [*overrides, *([f"run.steps={steps}"] * bool(steps))])
    steps = sc.run.steps
    params, st, out = Params.from_scenario(sc), initial_state(sc), []
    for k in range(steps):
        rec, st = simulate_step(sc, params, st)
        view = View({a["id"]: tuple(a["pos"]) for a in rec["agents"]},
                    [tuple(t["pos"]) for t in rec["targets"]], None, params.sensing_radius,
                    params.comm_radius, params.method, params.sigma2,
                    tuple(tuple(e) for e in rec["mst_edges"]))
        pos = np.array([a["pos"] for a in rec["agents"]])
        gap = math.nan if ref is None else float(np.linalg.norm(pos - ref[k], axis=1).mean())
        out.append({"connected": connected(view) == 1.0, "targets_covered": targets_covered(view),
                    "max_tree_link_ratio": max_tree_link_ratio(view), "divergence_m": gap,
                    "tree_components": tree_components(view), "pos": pos})
    return out


def measures(rows: list[dict]) -> dict[str, float]:
    """The four measures of one run from its per-step rows (``metrics.csv`` columns)."""
    ratio = [float(r["max_tree_link_ratio"]) for r in rows]
    return {"split": float(sum(float(r["tree_components"]) > 1 for r in rows)),
            "disconnected": float(sum(not r["connected"] for r in rows)),
            "broken": float(sum(not math.isnan(x) and x > 1.0 for x in ratio)),
            "covered": float(np.mean([float(r["targets_covered"]) for r in rows[-30:]])),
            "divergence": float(np.mean([float(r["divergence_m"]) for r in rows]))}


def mean_sd(runs: list[dict[str, float]]) -> dict[str, tuple[float, float]]:
    """Mean and sample standard deviation over the seeds (0 with one seed), as the sweeps'
    bands."""
    return {k: (float(np.mean([r[k] for r in runs])),
                float(np.std([r[k] for r in runs], ddof=1)) if len(runs) > 1 else 0.0)
            for k in MEASURES}


def simulate(steps: int | None, seeds: int, values: dict | None = None,
             ages=AGES) -> dict[str, dict]:
    """The grids by direct simulation: {grid name: {(value, age): mean_sd}}; ``values``: the
    varied values by grid name (default: every grid, its own values); ``steps``: None keeps
    each scenario's own."""
    out = {}
    for name, (scenario, key, default, sets) in GRIDS.items():
        if values is not None and name not in values:
            continue
        ref = np.array([r["pos"] for r in rows_of_run(scenario, [], steps, None)])
        out[name] = {(v, a): mean_sd([measures(rows_of_run(
            scenario, [*sets, f"{key}={v}", f"faults.max_age_steps={a}", f"faults.seed={s}"],
            steps, ref)) for s in range(seeds)])
            for v in (default if values is None else values[name]) for a in ages}
    return out


def _cell(text: str):
    return text == "true" if text in ("true", "false") else float(text or "nan")


def from_sweep(path: Path, key: str) -> dict:
    """One grid from a sweep's ``sweep_steps.csv``: {(value, age): mean_sd}."""
    runs: dict[tuple, list[dict]] = defaultdict(list)
    with open(path, newline="", encoding="utf-8") as f:
        for row in csv.DictReader(f):
            at = (float(row[key]), int(float(row["faults.max_age_steps"])), row["seed"])
            runs[at].append({k: _cell(row[k]) for k in COLUMNS})
    points: dict[tuple, list[dict]] = defaultdict(list)
    for (v, a, _), rows in sorted(runs.items()):
        points[(v, a)].append(measures(rows))
    return {p: mean_sd(r) for p, r in points.items()}


def table(name: str, grid: dict) -> str:
    key = GRIDS[name][1].split(".")[1]
    lines = [f"{key:>11} age  " + "".join(f"{m:>17}" for m in MEASURES)]
    for (v, a), m in grid.items():
        lines.append(f"{v:11.1f} {a:3d}  " + "".join(f"{m[k][0]:9.2f} ± {m[k][1]:5.2f}"
                                                    for k in MEASURES))
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, help="steps per run (direct; default: the scenario's)")
    ap.add_argument("--seeds", type=int, default=5, help="fault seeds 0 ... N-1 (direct)")
    ap.add_argument("--sweeps", help="read the sweeps' sweep_steps.csv under this directory")
    ap.add_argument("--out", default="docs/figures")
    args = ap.parse_args()
    if args.sweeps:
        grids = {name: from_sweep(Path(args.sweeps) / name / "sweep_steps.csv", g[1])
                 for name, g in GRIDS.items()}
    else:
        grids = simulate(args.steps, args.seeds)
    for name, grid in grids.items():
        print(f"{name}\n{table(name, grid)}\n")
    from benchmarks.study_besteffort_figures import figures

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    print("figures:", *figures(grids, out))


if __name__ == "__main__":
    main()
