"""Parametric studies (Tardós et al. 2018, Sec. 5, Figs. 9-17): ``covtrack sweep SWEEP.toml``.

A sweep file names a base scenario, one scenario key to vary with its values (plus keys linked to
it, ``r = 2 s``), the steps and the metric to plot.  Every value becomes one case: the base
scenario with ``--set`` overrides (``common.scenario.schema.load``), run centralised in a pool of
``spawn``-ed worker processes, or with ``--distributed`` as real processes, one case after the
other.  ``<out>/<name>/`` gets one run directory per case, ``<name>.png`` (the metric per step,
one curve per value, as the paper's figures), ``<name>_layouts.png`` (every case's last step),
``<name>.csv`` (one row per case), ``sweep.json``, and with ``[limit]`` the trackable limit
(``docs/reproduction.md``, with the sweep-file format).
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import shutil
import sys
from pathlib import Path

from covtrack.common.scenario.schema import Scenario, ScenarioError
from covtrack.supervisor.study.sweep_spec import (  # noqa: F401 - re-exported: the sweep's public interface
    METRICS,
    Case,
    Limit,
    Sweep,
    _near_base,
    block_layout,
    expand,
    limit_cases,
    limit_values,
    load_sweep,
)

SETTLE_TOL = 0.05  # steps to settle: the metric stays within 5% of its final value
COLUMNS = ("case", "value", "final_cost_H", "final_sum_dist_to_center",
           "final_mean_dist_to_center", "final_targets_covered", "n_targets", "steps_to_settle",
           "steps_to_cover_all", "outcome", "run_dir")
LIMIT_COLUMNS = ("value", "final_targets_covered", "min_covered_in_window", "n_targets",
                 "final_sum_dist_to_center", "final_cost_H", "trackable", "run_dir")
MARKER, MAX_WORKERS = ".covtrack-sweep", 256  # the sweep folder's marker file; --workers at most
def steps_to_settle(series: list[float], tol: float = SETTLE_TOL) -> int:
    """The first step k after which the metric stays within ``tol`` x |final| of its final
    value (k = last step: it had not settled)."""
    final = series[-1]
    k = len(series) - 1
    while k > 0 and abs(series[k - 1] - final) <= tol * abs(final):
        k -= 1
    return k


def steps_to_cover_all(covered: list[float], n_targets: int) -> int | None:
    """The first step from which every target is covered up to the end (None: not at the end)."""
    if not covered or covered[-1] < n_targets:
        return None
    k = len(covered) - 1
    while k > 0 and covered[k - 1] >= n_targets:
        k -= 1
    return k


def run_case(sc: Scenario, out: Path, distributed: bool, run_id: str) -> dict:
    """One case, centralised or as real processes (a top-level function: workers pickle it)."""
    if distributed:
        from covtrack.supervisor.run.launch import run_distributed

        summary = run_distributed(sc, out, run_id, rerun="off", progress=False)
    else:
        from covtrack.supervisor.run.central import run_centralized

        summary = run_centralized(sc, out, rerun="off", progress=False)
    return {"outcome": summary["outcome"], "wall_time_s": summary["wall_time_s"],
            "error": summary.get("error")}


def _execute(jobs: list[tuple], workers: int, progress: bool) -> list[dict]:
    """Run the jobs: in ``workers`` spawned processes, or here one after the other."""
    from covtrack.supervisor.output.progress import Progress

    bar = Progress(len(jobs), "cases", enabled=progress)
    results: list = [None] * len(jobs)
    if workers <= 1:
        for n, job in enumerate(jobs):
            results[n] = run_case(*job)
            bar.update()
        return results
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
        futures = {pool.submit(run_case, *job): n for n, job in enumerate(jobs)}
        for fut in as_completed(futures):
            results[futures[fut]] = fut.result()
            bar.update()
    return results


def case_row(case: Case, run_dir: Path, metric: str, outcome: str) -> dict:
    """The CSV row of one case, from its run directory's metrics.csv."""
    from covtrack.supervisor.output.rundir import read_metrics

    rows = read_metrics(run_dir)
    if not rows:  # a failed distributed case
        return {**dict.fromkeys(COLUMNS), "case": case.slug, "value": case.value,
                "outcome": outcome, "run_dir": str(run_dir)}
    last, n = rows[-1], case.scenario.n_targets
    return {"case": case.slug, "value": case.value, "final_cost_H": last["cost_H"],
            "final_sum_dist_to_center": last["sum_dist_to_center"],
            "final_mean_dist_to_center": last["mean_dist_to_center"],
            "final_targets_covered": int(last["targets_covered"]), "n_targets": n,
            "steps_to_settle": steps_to_settle([r[metric] for r in rows]),
            "steps_to_cover_all": steps_to_cover_all([r["targets_covered"] for r in rows], n),
            "outcome": outcome, "run_dir": str(run_dir)}


def limit_row(case: Case, run_dir: Path, window: int, outcome: str) -> dict:
    from covtrack.supervisor.output.rundir import read_metrics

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


def _write_csv(path: Path, columns: tuple, rows: list[dict]) -> None:
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=columns)
        w.writeheader()
        w.writerows({k: ("" if r[k] is None else r[k]) for k in columns} for r in rows)


def _prepare(out: Path) -> None:
    """An empty output directory; a previous sweep's output (it has the marker) is replaced."""
    if out.exists():
        if not (out / MARKER).exists():
            if any(out.iterdir()):
                raise ScenarioError(f"{out}: exists and is not a sweep's output; not replacing it")
        else:
            shutil.rmtree(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / MARKER).write_text("written by covtrack sweep; replaced by the next run\n")


def _figures(sw: Sweep, out: Path, cases: list[Case]) -> list[str]:
    from covtrack.supervisor.output.plots import PLOT_METRICS, plot_sweep
    from covtrack.supervisor.output.rundir import read_metrics
    from covtrack.supervisor.output.sweep_figures import plot_sweep_layouts

    rows = {c.slug: read_metrics(out / c.slug) for c in cases}
    values, written = [c.value for c in cases], []  # numbers: a sequential colormap, in order
    for n, metric in enumerate((sw.metric, *sw.extra_metrics)):
        series = {c.label: [r[metric] for r in rows[c.slug]] for c in cases}
        png = out / (f"{sw.name}.png" if n == 0 else f"{sw.name}_{metric}.png")
        ylabel = sw.ylabel if n == 0 else PLOT_METRICS.get(metric, metric)
        plot_sweep(png, series, ylabel, sw.title, values=values)
        written.append(png.name)
    done = [(c.label, out / c.slug) for c in cases if (out / c.slug / "summary.json").exists()]
    if done:  # the final layout of every case, side by side (the paper's Fig. 9)
        written += [plot_sweep_layouts(out / f"{sw.name}_layouts.png", done, sw.title)[0].name]
    return written


def run_sweep(sw: Sweep, out_root: Path, *, workers: int | None = None,
              distributed: bool = False, progress: bool = True, limit: bool = True) -> dict:
    """Run every case (and the ``[limit]`` grid); write the figures, CSVs and sweep.json."""
    import time

    t0 = time.perf_counter()
    cases, extra = expand(sw), (limit_cases(sw) if limit else [])
    out = Path(out_root) / sw.name
    if distributed:  # every case is checked before the first one starts
        from covtrack.supervisor import preflight

        for c in (*cases, *extra):
            preflight.processes(c.scenario)
    _prepare(out)
    workers = 1 if distributed else max(1, workers or os.cpu_count() or 1)
    jobs = [(c.scenario, out / c.slug, distributed, c.scenario.run.name)
            for c in (*cases, *extra)]
    results = _execute(jobs, workers, progress)
    results, lresults = results[:len(cases)], results[len(cases):]
    pairs = list(zip(cases, results, strict=True))
    rows = [case_row(c, out / c.slug, sw.metric, r["outcome"]) for c, r in pairs]
    _write_csv(out / f"{sw.name}.csv", COLUMNS, rows)
    summary = {"sweep": sw.name, "source": sw.source, "base": str(sw.base), "key": sw.key,
               "mode": "distributed" if distributed else "centralized", "workers": workers,
               "steps": sw.steps, "metric": sw.metric, "settle_tolerance": SETTLE_TOL,
               "cases": [{"value": c.value, "run_dir": c.slug, "overrides": list(c.overrides),
                          "outcome": r["outcome"], "error": r["error"]}
                         for c, r in pairs],
               "figures": _figures(sw, out, cases), "table": f"{sw.name}.csv"}
    if extra:
        lrows = [limit_row(c, out / c.slug, sw.limit.window_steps, r["outcome"])
                 for c, r in zip(extra, lresults, strict=True)]
        _write_csv(out / "limit.csv", LIMIT_COLUMNS, lrows)
        best, first_bad = max_trackable(lrows)
        summary.update({sw.limit.name: best, "first_untrackable_value": first_bad,
                        "limit_grid": limit_values(sw.limit), "limit_table": "limit.csv",
                        "limit_definition": "all targets covered at every one of the last "
                        f"{sw.limit.window_steps} of {sw.steps} steps"})
    summary["wall_time_s"] = time.perf_counter() - t0
    (out / "sweep.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary


def _add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("sweep_file", help="a sweep TOML file (scenarios/sweeps/*.toml)")
    p.add_argument("--out", default="runs/sweeps", help="output root (default runs/sweeps)")
    p.add_argument("--workers", type=int, default=None,
                   help=f"parallel worker processes for centralised cases, 1 to {MAX_WORKERS} "
                        "(default: CPU count)")
    p.add_argument("--distributed", action="store_true",
                   help="run each case as real processes over Zenoh, one case at a time")
    p.add_argument("--steps", type=int, default=None, help="replace the sweep file's steps")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario key in every case (repeatable), after sweep.set")
    p.add_argument("--no-limit", action="store_true", help="skip the [limit] grid")
    p.add_argument("--no-progress", action="store_true")


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Add ``covtrack sweep`` to the CLI's subparsers."""
    p = subparsers.add_parser("sweep", help="run a parametric study (scenarios/sweeps/*.toml)")
    _add_arguments(p)
    return p


def _check_args(args) -> None:
    """The flags that the sweep file does not check (before anything is written)."""
    from covtrack.supervisor.preflight import UsageError

    if args.workers is not None:
        if args.distributed:
            raise UsageError(f"--workers: --distributed runs one case at a time, got "
                             f"--workers {args.workers}")
        if not 1 <= args.workers <= MAX_WORKERS:
            raise UsageError(f"--workers: must be in [1, {MAX_WORKERS}], got {args.workers}")


def cmd_sweep(args) -> int:
    from covtrack.supervisor import preflight

    _check_args(args)
    sw = load_sweep(args.sweep_file, args.steps, tuple(args.overrides))
    preflight.out_dir(Path(args.out))
    s = run_sweep(sw, Path(args.out), workers=args.workers, distributed=args.distributed,
                  progress=not args.no_progress, limit=not args.no_limit)
    out = Path(args.out) / sw.name
    with open(out / s["table"], newline="") as f:
        for row in csv.DictReader(f):
            print(_describe(row))
    if sw.limit is not None and sw.limit.name in s:
        print(f"{sw.limit.name} = {s[sw.limit.name]} ({s['limit_definition']})")
    failed = [c for c in s["cases"] if c["outcome"] != "completed"]
    print(f"{len(s['cases']) - len(failed)}/{len(s['cases'])} cases completed in "
          f"{s['wall_time_s']:.1f} s -> {out}")
    return 0 if not failed else 1


def _describe(row: dict) -> str:
    return (f"{row['value']:>10}: H = {float(row['final_cost_H']):8.3f}  "
            f"sum d = {float(row['final_sum_dist_to_center']):7.3f}  "
            f"mean d = {float(row['final_mean_dist_to_center']):6.3f}  "
            f"covered {row['final_targets_covered']}/{row['n_targets']}  "
            f"settle {row['steps_to_settle']}  {row['outcome']}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m supervisor.study.sweep", description=__doc__)
    _add_arguments(parser)
    args = parser.parse_args(argv)
    try:
        return cmd_sweep(args)
    except ScenarioError as exc:
        print(f"covtrack: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
