"""The parametric study in both information models, side by side (docs/reproduction.md).

    covtrack sweep scenarios/sweeps/NAME.toml --out OUT/service --set tracking.information=service
    covtrack sweep scenarios/sweeps/NAME.toml --out OUT/network --set tracking.information=network
    .venv/bin/python -m benchmarks.compare_models OUT [NAME ...] [--figure PNG]

For every sweep found under both ``OUT/service`` and ``OUT/network``, one Markdown row per case:
the final targets covered, Σd and H in each model, the steps until every target stays covered,
and the first step at which every target was known to the network (from ``steps.jsonl``'s
``known_targets``; "never" if some target stayed unknown); then the [limit] result of each
model when the sweep has one.  ``--figure PNG`` also draws, for the ``agents`` sweep's cases
of 8, 12 and 16 agents, Σd per step in both models and the targets the network knew per step.
"""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path

from covtrack.supervisor.output.rundir import read_steps

SWEEPS = ("velocity", "sensing_radius", "comm_radius", "agents", "method")


def _rows(path: Path) -> dict[str, dict]:
    with open(path, newline="") as f:
        return {r["case"]: r for r in csv.DictReader(f)}


def first_all_known(run_dir: Path, n_targets: int) -> str:
    for rec in read_steps(run_dir):
        known = {t for a in rec["agents"] for t in a.get("known_targets", ())}
        if len(known) == n_targets:
            return str(rec["step"])
    return "never"


def _fmt(x: str) -> str:
    return f"{float(x):.1f}" if x not in ("", None) else "—"


def main(out: Path, names: list[str]) -> None:
    print("| sweep | value | covered service | covered network | Σd service | Σd network "
          "| H service | H network | all covered from (s / n) | all known from |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    limits = []
    for name in names:
        svc, net = out / "service" / name, out / "network" / name
        if not (svc / f"{name}.csv").exists() or not (net / f"{name}.csv").exists():
            continue
        a, b = _rows(svc / f"{name}.csv"), _rows(net / f"{name}.csv")
        for case in a:
            s, n = a[case], b[case]
            known = first_all_known(Path(n["run_dir"]), int(n["n_targets"]))
            print(f"| {name} | {s['value']} | {s['final_targets_covered']}/{s['n_targets']} | "
                  f"{n['final_targets_covered']}/{n['n_targets']} | "
                  f"{_fmt(s['final_sum_dist_to_center'])} | {_fmt(n['final_sum_dist_to_center'])}"
                  f" | {_fmt(s['final_cost_H'])} | {_fmt(n['final_cost_H'])} | "
                  f"{s['steps_to_cover_all'] or '—'} / {n['steps_to_cover_all'] or '—'} | "
                  f"{known} |")
        for model, d in (("service", svc), ("network", net)):
            meta = json.loads((d / "sweep.json").read_text())
            for key, value in meta.items():
                if key.startswith("max_trackable"):
                    limits.append(f"{name} {model}: {key} = {value}")
    for line in limits:
        print(f"\n{line}")


def figure(out: Path, png: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from covtrack.supervisor.output.rundir import read_metrics

    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4), constrained_layout=True)
    colors = {8: "tab:green", 12: "tab:orange", 16: "tab:red"}
    for n, color in colors.items():
        for model, style in (("service", "--"), ("network", "-")):
            (case,) = (out / model / "agents").glob(f"*_{n}")
            rows = read_metrics(case)
            ax.plot([r["step"] for r in rows], [r["sum_dist_to_center"] for r in rows], style,
                    color=color, label=f"{n} agents, {model}")
            if model == "network":
                known = [len({t for a in rec["agents"] for t in a["known_targets"]})
                         for rec in read_steps(case)]
                bx.plot(range(len(known)), known, color=color, label=f"{n} agents")
    ax.set(xlabel="step k", ylabel="Σd to the targets' centre [m]",
           title="agents sweep: service (dashed) vs network (solid)")
    bx.set(xlabel="step k", ylabel="targets known to the network [count]",
           title="network model: targets any tree knew")
    bx.yaxis.get_major_locator().set_params(integer=True)
    ax.legend(fontsize=8)
    bx.legend(fontsize=8)
    fig.savefig(png, dpi=150)
    print(f"figure: {png}")


if __name__ == "__main__":
    args = sys.argv[1:]
    png = None
    if "--figure" in args:
        at = args.index("--figure")
        png, args = Path(args[at + 1]), args[:at] + args[at + 2:]
    main(Path(args[0]), args[1:] or list(SWEEPS))
    if png is not None:
        figure(Path(args[0]), png)
