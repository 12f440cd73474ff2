"""The best-effort study (docs/robustness.md): what the paper's connectivity guarantee becomes
when robots act on what they actually received.

    .venv/bin/python -m benchmarks.study_besteffort [--steps 60] [--seeds 5] [--out docs/figures]

The base experiment (6 agents, fictitious boundaries, 3 x 4 targets at 0.3 m/step), centralised
(a distributed best-effort run equals it: tests/test_besteffort*.py), for every loss in
0 ... 0.5, ``faults.max_age_steps`` in {0, 1, 3} and ``faults.seed`` in 0 ... seeds-1; plus a
deadline study (latency 5 ms + jitter 10 ms, deadline 6 ... 15 ms, no loss).  Per run:

- ``disconnected``: steps whose true r-disk graph (true positions) is not connected;
- ``broken``: steps whose kept tree has a link longer than r between true positions;
- ``covered``: mean targets covered over the last 30 steps;
- ``divergence``: mean over steps and agents of |p_i(k) best effort - p_i(k) reliable| [m].

Prints one table row per (loss, max_age) with mean ± sd over the seeds and writes
``besteffort.png`` (three panels against loss, one curve per max_age) and
``besteffort_deadline.png``.  Written as a script because ``covtrack sweep`` runs one varied key
(scenarios/sweeps/besteffort.toml is its one-key version).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from covtrack.common.centralized import initial_state, simulate_step
from covtrack.common.control.lloyd import Params
from covtrack.common.metrics import View, connected, max_tree_link_ratio, targets_covered
from covtrack.common.scenario.schema import load

LOSSES = (0.0, 0.1, 0.2, 0.3, 0.4, 0.5)
AGES = (0, 1, 3)
DEADLINES = (6.0, 8.0, 10.0, 12.0, 15.0)


def records(overrides: list[str], steps: int) -> tuple[list[dict], Params]:
    sc = load("scenarios/base.toml", [f"run.steps={steps}", *overrides])
    params, st, out = Params.from_scenario(sc), initial_state(sc), []
    for _ in range(steps):
        rec, st = simulate_step(sc, params, st)
        out.append(rec)
    return out, params


def measures(recs: list[dict], params: Params, ref: np.ndarray) -> dict[str, float]:
    dis = broken = 0
    covered = []
    for rec in recs:
        view = View({a["id"]: tuple(a["pos"]) for a in rec["agents"]},
                    [tuple(t["pos"]) for t in rec["targets"]], None, params.sensing_radius,
                    params.comm_radius, params.method, params.sigma2,
                    tuple(tuple(e) for e in rec["mst_edges"]))
        dis += connected(view) == 0.0
        ratio = max_tree_link_ratio(view)
        broken += not math.isnan(ratio) and ratio > 1.0
        covered.append(targets_covered(view))
    pos = np.array([[a["pos"] for a in r["agents"]] for r in recs])
    return {"disconnected": dis, "broken": broken, "covered": float(np.mean(covered[-30:])),
            "divergence": float(np.linalg.norm(pos - ref, axis=2).mean())}


def study(steps: int, seeds: int) -> tuple[dict, dict]:
    rel, params = records([], steps)
    ref = np.array([[a["pos"] for a in r["agents"]] for r in rel])
    grid, deadline = {}, {}
    for loss in LOSSES:
        for age in AGES:
            runs = [measures(*records(['faults.delivery="best-effort"', f"faults.loss={loss}",
                                       f"faults.max_age_steps={age}", f"faults.seed={s}"],
                                      steps), ref) for s in range(seeds)]
            grid[(loss, age)] = {k: (np.mean([r[k] for r in runs]), np.std([r[k] for r in runs]))
                                 for k in runs[0]}
    for d in DEADLINES:
        runs = [measures(*records(['faults.delivery="best-effort"', "faults.latency_ms=5.0",
                                   "faults.jitter_ms=10.0", f"faults.deadline_ms={d}",
                                   f"faults.seed={s}"], steps), ref) for s in range(seeds)]
        deadline[d] = {k: (np.mean([r[k] for r in runs]), np.std([r[k] for r in runs]))
                       for k in runs[0]}
    return grid, deadline


PANELS = (("disconnected", "steps with the true r-disk graph disconnected"),
          ("covered", "targets covered (mean, last 30 steps)"),
          ("divergence", "mean distance to the reliable run [m]"))


def _count_axis(ax) -> None:
    """A count of steps: integer ticks from 0, so that an all-zero panel reads as 0."""
    ax.set_ylim(bottom=-0.5, top=max(5.0, ax.get_ylim()[1]))
    ax.yaxis.get_major_locator().set_params(integer=True)


def figures(grid: dict, deadline: dict, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(11, 3.4), layout="constrained")
    for ax, (key, label) in zip(axes, PANELS, strict=True):
        for age in AGES:
            m = [grid[(loss, age)][key][0] for loss in LOSSES]
            sd = [grid[(loss, age)][key][1] for loss in LOSSES]
            ax.errorbar(LOSSES, m, yerr=sd, capsize=3, marker="o", label=f"max_age_steps={age}")
        ax.set_xlabel("loss of every link")
        ax.set_ylabel(label, fontsize=8)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    _count_axis(axes[0])
    fig.suptitle("Best-effort delivery, base setup (mean ± sd over fault seeds)")
    fig.savefig(out / "besteffort.png", dpi=150)
    fig, axes = plt.subplots(1, 3, figsize=(11, 3.4), layout="constrained")
    for ax, (key, label) in zip(axes, PANELS, strict=True):
        ax.errorbar(DEADLINES, [deadline[d][key][0] for d in DEADLINES],
                    yerr=[deadline[d][key][1] for d in DEADLINES], capsize=3, marker="o")
        ax.set_xlabel("deadline [ms] (latency 5 ms + jitter U[0, 10] ms)")
        ax.set_ylabel(label, fontsize=8)
        ax.grid(alpha=0.3)
    _count_axis(axes[0])
    fig.suptitle("Best-effort delivery: deadline against latency (no loss, no reuse)")
    fig.savefig(out / "besteffort_deadline.png", dpi=150)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=60)
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--out", default="docs/figures")
    args = ap.parse_args()
    grid, deadline = study(args.steps, args.seeds)
    print("loss  age  disconnected    broken        covered        divergence [m]")
    for (loss, age), m in grid.items():
        print(f"{loss:4.1f} {age:4d}  " + "  ".join(f"{m[k][0]:6.2f} ± {m[k][1]:5.2f}"
                                                   for k in ("disconnected", "broken", "covered",
                                                             "divergence")))
    print("deadline_ms  disconnected    broken        covered        divergence [m]")
    for d, m in deadline.items():
        print(f"{d:11.1f}  " + "  ".join(f"{m[k][0]:6.2f} ± {m[k][1]:5.2f}"
                                        for k in ("disconnected", "broken", "covered",
                                                  "divergence")))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    figures(grid, deadline, out)
    print(f"figures: {out / 'besteffort.png'}, {out / 'besteffort_deadline.png'}")


if __name__ == "__main__":
    main()
