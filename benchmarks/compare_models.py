"""The parametric study in both information models, side by side (docs/reproduction.md).

    covtrack sweep scenarios/sweeps/NAME.toml --out OUT/service --set tracking.information=service
    covtrack sweep scenarios/sweeps/NAME.toml --out OUT/network --set tracking.information=network
    .venv/bin/python -m benchmarks.compare_models OUT [NAME ...]

For every sweep found under both ``OUT/service`` and ``OUT/network``, one Markdown row per case:
the final targets covered, Σd and H in each model, the steps until every target stays covered,
and the first step at which every target was known to the network (from ``steps.jsonl``'s
``known_targets``; "never" if some target stayed unknown); then the [limit] result of each
model when the sweep has one.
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


if __name__ == "__main__":
    main(Path(sys.argv[1]), sys.argv[2:] or list(SWEEPS))
