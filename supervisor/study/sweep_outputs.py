"""What a sweep writes from its cases' run directories: the tables and the figures.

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
from covtrack.supervisor.study.sweep_spec import Sweep, label

SETTLE_TOL = 0.05  # steps to settle: the metric stays within 5% of its final value
COLUMNS = ("case", "value", "final_cost_H", "final_sum_dist_to_center",
           "final_mean_dist_to_center", "final_targets_covered", "n_targets", "steps_to_settle",
           "steps_to_cover_all", "outcome", "run_dir")
LIMIT_COLUMNS = ("value", "final_targets_covered", "min_covered_in_window", "n_targets",
                 "final_sum_dist_to_center", "final_cost_H", "trackable", "run_dir")
STEPS_TABLE = "sweep_steps.csv"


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
    rows = read_metrics(run_dir)
    if not rows:  # a failed distributed case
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
    rows = read_metrics(run_dir)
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
    rows = {case.slug: read_metrics(out / case.slug) for case in cases}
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


def _mean_sd(runs: list[list[float]]) -> tuple[list[float], list[float]]:
    """Per step: the mean over the runs that reached it, and the sample standard deviation
    (n − 1) where at least two did (NaN elsewhere)."""
    import numpy as np

    length = max((len(r) for r in runs), default=0)
    a = np.full((len(runs), length), np.nan)
    for n, r in enumerate(runs):
        a[n, :len(r)] = r
    count = np.isfinite(a).sum(axis=0)
    total = np.where(np.isfinite(a), a, 0.0).sum(axis=0)
    mean = np.where(count > 0, total / np.maximum(count, 1), np.nan)
    dev = np.where(np.isfinite(a), (a - mean) ** 2, 0.0).sum(axis=0)
    sd = np.where(count > 1, np.sqrt(dev / np.maximum(count - 1, 1)), np.nan)
    return mean.tolist(), sd.tolist()


def curves(sw: Sweep, cases: list[Case], out: Path, metric: str) -> dict:
    """The arguments of ``plot_sweep`` for one metric: per grid point (its label) the mean over
    its replicates, their spread, the first key's value (colours) and the second key's style."""
    points: dict[int, list[Case]] = {}
    for c in cases:
        points.setdefault(c.point, []).append(c)
    series, spread, values, styles = {}, {}, [], {}
    second = sw.axes[1].values if len(sw.axes) > 1 else ()
    for group in points.values():
        runs = [[float(r[metric]) for r in read_metrics(out / c.slug)] for c in group]
        first = group[0]
        series[first.label], spread[first.label] = _mean_sd(runs)
        values.append(first.values[0])
        if second:
            styles[first.label] = ("-", "--", ":", "-.")[second.index(first.values[1]) % 4]
    return {"series": series, "spread": spread if sw.seeds else None, "values": values,
            "styles": styles or None,
            "panels": {g[0].label: _panel(sw, g[0].values) for g in points.values()}
            if second else None}


def _panel(sw: Sweep, values: tuple) -> tuple[str, str]:
    """(panel title, curve label) of a grid point: its other keys' legends, its first key's."""
    def part(n: int) -> str:
        return label(sw.axes[n].legend, values[n], sw.source, f"vary[{n}].legend")

    return ", ".join(part(n) for n in range(1, len(values))), part(0)


IDENTICAL_KEYS_SKIPPED = ("step_wall_ms",)  # a replicate's own timing, never the same


def identical_replicates(sw: Sweep, cases: list[Case], out: Path) -> bool:
    """Every grid point's replicates wrote the same metrics.csv values (``step_wall_ms``
    aside), at two seeds or more: the scenario has no randomness the seeds reach."""
    if len(sw.seeds) < 2:
        return False
    points: dict[int, list[list[dict]]] = {}
    for c in cases:
        rows = [{k: v for k, v in r.items() if k not in IDENTICAL_KEYS_SKIPPED}
                for r in read_metrics(out / c.slug)]
        points.setdefault(c.point, []).append(rows)
    return all(_same_rows(runs[0], other) for runs in points.values() for other in runs[1:])


def _same_rows(a: list[dict], b: list[dict]) -> bool:
    """Equal row by row, nan equal to nan."""
    def same(x, y) -> bool:
        return x == y or (isinstance(x, float) and isinstance(y, float) and x != x and y != y)

    return len(a) == len(b) and all(
        ra.keys() == rb.keys() and all(same(ra[k], rb[k]) for k in ra)
        for ra, rb in zip(a, b, strict=True))


def replicates_note(sw: Sweep, cases: list[Case], out: Path) -> str | None:
    """What the curves of a sweep with replicates are: "mean ± sd over N seeds of KEYS", or
    "identical replicates (N seeds of KEYS)" when every seed gave the same values (no band
    then: it would be zero); None without replicates."""
    if not sw.seeds:
        return None
    over = f"{len(sw.seeds)} seeds of {' and '.join(sw.seed_keys)}"
    if identical_replicates(sw, cases, out):
        return f"identical replicates ({over})"
    return f"mean ± sd over {over}"


def figure_names(sw: Sweep) -> dict[str, str]:
    """metric -> the stem of its figure in plots/: ``<name>``, ``<name>_<metric>``."""
    return {m: sw.name if n == 0 else f"{sw.name}_{m}"
            for n, m in enumerate((sw.metric, *sw.extra_metrics))}


def curve_figure(sw: Sweep, out: Path, cases: list[Case], metric: str | None = None, *,
                 style=None, ax=None, note: str | None = None):
    """The figure of one metric's curves (``figure_series.sweep_figure``); ``note``: the
    replicates' (``replicates_note``, computed if not given)."""
    from covtrack.supervisor.output.figure_series import sweep_figure
    from covtrack.supervisor.output.plots import PLOT_METRICS

    metric = metric or sw.metric
    ylabel = sw.ylabel if metric == sw.metric else PLOT_METRICS.get(metric, metric)
    note = replicates_note(sw, cases, out) if note is None else note
    args = curves(sw, cases, out, metric)
    if note and note.startswith("identical"):
        args["spread"] = None
    return sweep_figure(ylabel=ylabel, title=sw.title, style=style, ax=ax, note=note, **args)


def layout_cases(sw: Sweep, out: Path, cases: list[Case]) -> tuple[list, tuple | None]:
    """(label, run directory) of every grid point's first replicate that finished, and the
    panels' shape: a two-key grid (at most 4 values of the second key) is laid out as the
    grid, a row per value of the first key, a column per the second's."""
    firsts: dict[int, tuple[str, Path]] = {}
    for c in cases:  # the final layout of every grid point, side by side (the paper's Fig. 9)
        if c.point not in firsts and (out / c.slug / "summary.json").exists():
            seed = f" (seed {c.seed})" if sw.seeds else ""
            firsts[c.point] = (c.label + seed, out / c.slug)
    grid = (len(sw.axes) == 2 and len(sw.axes[1].values) <= 4
            and len(firsts) == len(sw.axes[0].values) * len(sw.axes[1].values))
    shape = (len(sw.axes[0].values), len(sw.axes[1].values)) if grid else None
    return list(firsts.values()), shape


def figures(sw: Sweep, out: Path, cases: list[Case], formats=("png",), *,
            style=None) -> list[str]:
    """The metric figures and the layouts figure of the sweep in ``out``, written into
    ``out/plots/`` in ``style`` (default: the paper style); every file written (the PNGs and
    the other ``formats`` beside them), relative to ``out``."""
    from covtrack.supervisor.output.figure_style import FigureStyle, save, style_context
    from covtrack.supervisor.output.sweep_figures import plot_sweep_layouts

    style = style or FigureStyle()
    dest = out / "plots"
    note = replicates_note(sw, cases, out) or ""
    written: list[Path] = []
    for metric, stem in figure_names(sw).items():
        with style_context(style):
            written += save(curve_figure(sw, out, cases, metric, style=style, note=note),
                            dest / f"{stem}.png", formats)
    firsts, shape = layout_cases(sw, out, cases)
    if firsts:
        written += plot_sweep_layouts(dest / f"{sw.name}_layouts.png", firsts,
                                      sw.title if style.titles else None, formats=formats,
                                      shape=shape, style=style)
    return [str(p.relative_to(out)) for p in written]


def finished(out: Path) -> tuple[Sweep, list[Case]]:
    """The sweep and its cases of a finished sweep's folder ``out``, from the sweep file, steps,
    ``--set`` items and seeds its sweep.json records (a ScenarioError if that file is gone)."""
    import json

    from covtrack.common.scenario.schema import ScenarioError
    from covtrack.supervisor.study.sweep_cases import expand
    from covtrack.supervisor.study.sweep_spec import load_sweep

    meta = json.loads((out / "sweep.json").read_text(encoding="utf-8"))
    src = Path(meta["source"])
    if not src.is_file():
        raise ScenarioError(f"{out / 'sweep.json'}: source: the sweep file {str(src)!r} is "
                            "gone, so the cases cannot be listed again")
    reps = meta.get("replicates")
    sw = load_sweep(src, meta["steps"], tuple(meta.get("sets", ())),
                    tuple(reps["seeds"]) if reps else None)
    return sw, expand(sw)


def replot_sweep(out: Path, formats=("png",), *, style=None) -> list[Path]:
    """Draw a finished sweep's figures again (``covtrack plot SWEEP_DIR``) into its ``plots/``,
    where ``covtrack sweep`` wrote them, from its run directories; every path written."""
    sw, cases = finished(Path(out))
    return [Path(out) / name for name in figures(sw, Path(out), cases, formats, style=style)]
