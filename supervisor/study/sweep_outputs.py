"""What a sweep writes from its cases' run directories: the tables (the figures:
``sweep_curves``).

- ``<name>.csv``: one row per case (``COLUMNS``, then ``final_connected``, one column named
  after each varied key, ``replicate`` and ``seed``); settle and cover times are empty when the
  case never settled or never tracked (below);
- ``sweep_steps.csv``: the long per-step table, every case's ``metrics.csv`` rows with the
  case, each varied key, ``replicate`` and ``seed`` in front;
- ``limit.csv``: the ``[limit]`` grid (``LIMIT_COLUMNS``);
- the figures, in ``plots/``: the metric per step, one curve per grid point (the mean over the
  replicates, with a band of ± one sample standard deviation when there are several, unless
  every seed gave the same values: "identical replicates"), and every point's final layout
  side by side (its first replicate).

**Settle time**: the first step k after which the plotted metric stays within ``SETTLE_TOL``
(5 %) of its final value; empty if that is only the last step (it had not settled) or if the
case never tracked: some target was uncovered at the last step (a formation escaping slowly
keeps a distance metric within 5 % for many steps: that is not a steady state of tracking).
"""

from __future__ import annotations

import csv
from pathlib import Path

from covtrack.supervisor.output.readers import read_metrics
from covtrack.supervisor.output.tidy import csv_line
from covtrack.supervisor.study.sweep_cases import Case
from covtrack.supervisor.study.sweep_spec import Sweep

SETTLE_TOL = 0.05  # steps to settle: the metric stays within 5% of its final value
COLUMNS = ("case", "value", "final_cost_H", "final_sum_dist_to_center",
           "final_mean_dist_to_center", "final_targets_covered", "n_targets", "steps_to_settle",
           "steps_to_cover_all", "outcome", "run_dir")
LIMIT_COLUMNS = ("value", "final_targets_covered", "min_covered_in_window", "n_targets",
                 "final_sum_dist_to_center", "final_cost_H", "trackable", "run_dir")
STEPS_TABLE = "sweep_steps.csv"


def case_metrics(run_dir: Path) -> list[dict]:
    """A case's metrics.csv rows; none for a case that failed before writing any."""
    return read_metrics(run_dir) if (Path(run_dir) / "metrics.csv").exists() else []


def steps_to_settle(series: list[float], tol: float = SETTLE_TOL) -> int | None:
    """The first step k after which the metric stays within ``tol`` x |final| of its final
    value; None if only the last step does (it had not settled)."""
    if not series:
        return None
    final = series[-1]
    k = len(series) - 1
    while k > 0 and abs(series[k - 1] - final) <= tol * abs(final):
        k -= 1
    return k if k < len(series) - 1 or len(series) == 1 else None


def steps_to_cover_all(covered: list[float], n_targets: int) -> int | None:
    """The first step from which every target is covered up to the end (None: not at the end)."""
    if not covered or covered[-1] < n_targets:
        return None
    k = len(covered) - 1
    while k > 0 and covered[k - 1] >= n_targets:
        k -= 1
    return k


def columns(sw: Sweep) -> tuple[str, ...]:
    """The per-case CSV's columns: the old ones first (other tools read them), then the rest."""
    return (*COLUMNS, "final_connected", *sw.keys, "replicate", "seed")


def _case_columns(sw: Sweep, case: Case) -> dict:
    value = case.value if len(sw.axes) == 1 else ", ".join(str(v) for v in case.values)
    return {"case": case.slug, "value": value, **dict(zip(sw.keys, case.values, strict=True)),
            "replicate": case.replicate, "seed": case.seed}


def case_row(sw: Sweep, case: Case, run_dir: Path, outcome: str) -> dict:
    """The CSV row of one case, from its run directory's metrics.csv."""
    rows = case_metrics(run_dir)
    if not rows:  # a failed case
        return {**dict.fromkeys(columns(sw)), **_case_columns(sw, case), "outcome": outcome,
                "run_dir": str(run_dir)}
    last, n = rows[-1], case.scenario.n_targets
    cover = steps_to_cover_all([r["targets_covered"] for r in rows], n)
    settle = steps_to_settle([r[sw.metric] for r in rows])
    return {**_case_columns(sw, case), "final_cost_H": last["cost_H"],
            "final_sum_dist_to_center": last["sum_dist_to_center"],
            "final_mean_dist_to_center": last["mean_dist_to_center"],
            "final_targets_covered": int(last["targets_covered"]), "n_targets": n,
            "steps_to_settle": settle if cover is not None else None,
            "steps_to_cover_all": cover, "final_connected": bool(last["connected"]),
            "outcome": outcome, "run_dir": str(run_dir)}


def limit_row(case: Case, run_dir: Path, window: int, outcome: str) -> dict:
    rows = case_metrics(run_dir)
    if outcome != "completed" or len(rows) < window:  # a failed case is not a tracked one
        return {**dict.fromkeys(LIMIT_COLUMNS), "value": case.value, "trackable": 0,
                "run_dir": str(run_dir)}
    n, low = case.scenario.n_targets, int(min(r["targets_covered"] for r in rows[-window:]))
    return {"value": case.value, "final_targets_covered": int(rows[-1]["targets_covered"]),
            "min_covered_in_window": low, "n_targets": n,
            "final_sum_dist_to_center": rows[-1]["sum_dist_to_center"],
            "final_cost_H": rows[-1]["cost_H"], "trackable": int(low >= n),
            "run_dir": str(run_dir)}


def max_trackable(rows: list[dict]) -> tuple[float | None, float | None]:
    """(the largest grid value below the first untrackable one, that first untrackable one)."""
    best = None
    for row in sorted(rows, key=lambda r: r["value"]):
        if not row["trackable"]:
            return best, row["value"]
        best = row["value"]
    return best, None


def write_csv(path: Path, cols: tuple, rows: list[dict]) -> None:
    """Cells as the run directory writes them (``tidy.cell``: true/false, empty for None)."""
    with open(path, "w", newline="", encoding="utf-8") as f:
        f.write(csv_line(cols))
        for r in rows:
            f.write(csv_line(r.get(k) for k in cols))


def write_steps(path: Path, sw: Sweep, cases: list[Case], out: Path) -> int:
    """``sweep_steps.csv``: every case's metrics rows with the case columns in front; the
    number of rows written."""
    from covtrack.supervisor.output.rundir import COLUMNS as METRIC_COLUMNS

    head = ("case", *sw.keys, "replicate", "seed")
    rows = {case.slug: case_metrics(out / case.slug) for case in cases}
    present = {k for case_rows in rows.values() for r in case_rows for k in r}
    metric_cols = [c for c in METRIC_COLUMNS if c in present] or list(METRIC_COLUMNS)
    n = 0
    with open(path, "w", newline="", encoding="utf-8") as f:  # the cases' columns only: no
        f.write(csv_line((*head, *metric_cols)))  # msgs_* of a centralised sweep
        for case in cases:
            front = _case_columns(sw, case)
            for row in rows[case.slug]:
                f.write(csv_line([*(front[k] for k in head), *(row.get(k) for k in metric_cols)]))
                n += 1
    return n


def read_csv(path: Path) -> list[dict]:
    with open(path, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))
