"""Parametric studies (Tardós et al. 2018, Sec. 5, Figs. 9-17): ``covtrack sweep SWEEP.toml``.

A sweep file names a base scenario, the keys to vary with their values (one key, or several as a
product grid; plus keys linked to them, ``r = 2 s``), optionally replicates over a list of seeds
(``run.seed``, ``faults.seed``), the steps and the metric to plot (``sweep_spec``).  Every grid
point and seed becomes one case (``sweep_cases``): the base scenario with ``--set`` overrides,
run centralised in a pool of ``spawn``-ed worker processes, or with ``--distributed`` as real
processes, one case after the other.  ``<out>/<name>/`` gets one run directory per case, the
figures, ``<name>.csv`` (one row per case), ``sweep_steps.csv`` (one row per case and step),
``sweep.json``, and with ``[limit]`` the trackable limit (``sweep_outputs``;
``docs/reproduction.md`` has the format and the outputs).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import re
import shutil
import sys
from pathlib import Path

from covtrack.common.scenario.schema import Scenario, ScenarioError
from covtrack.supervisor.output.tidy import strict_json
from covtrack.supervisor.study.sweep_cases import (  # noqa: F401 - the sweep's public interface
    Case,
    block_layout,
    expand,
    limit_cases,
    limit_values,
)
from covtrack.supervisor.study.sweep_cases import near_base as _near_base  # noqa: F401
from covtrack.supervisor.study.sweep_outputs import (  # noqa: F401
    COLUMNS,
    LIMIT_COLUMNS,
    SETTLE_TOL,
    STEPS_TABLE,
    case_row,
    columns,
    figures,
    limit_row,
    max_trackable,
    read_csv,
    steps_to_cover_all,
    steps_to_settle,
    write_csv,
    write_steps,
)
from covtrack.supervisor.study.sweep_spec import METRICS, Limit, Sweep, load_sweep  # noqa: F401

MARKER, MAX_WORKERS = ".covtrack-sweep", 256  # the sweep folder's marker file; --workers at most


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
        try:
            for fut in as_completed(futures):
                results[futures[fut]] = fut.result()
                bar.update()
        except KeyboardInterrupt:
            _stop_workers(pool)
            raise
    return results


def _stop_workers(pool, grace_s: float = 1.0) -> None:
    """A Ctrl-C: each worker is interrupted as well (its case's summary says so), and killed
    if it is not gone within ``grace_s``; the cases not started are cancelled."""
    import signal
    import time

    procs = list(getattr(pool, "_processes", {}).values())
    for proc in procs:
        with contextlib.suppress(OSError):
            os.kill(proc.pid, signal.SIGINT)
    deadline = time.monotonic() + grace_s
    for proc in procs:
        proc.join(max(0.0, deadline - time.monotonic()))
        if proc.is_alive():
            proc.kill()
            proc.join(1.0)
    pool.shutdown(wait=True, cancel_futures=True)  # its queues closed: nothing left behind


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


def _case_entry(sw: Sweep, c: Case, r: dict) -> dict:
    return {"value": c.value if len(sw.axes) == 1 else list(c.values),
            "values": dict(zip(sw.keys, c.values, strict=True)), "label": c.label,
            "replicate": c.replicate, "seed": c.seed, "run_dir": c.slug,
            "overrides": list(c.overrides), "outcome": r["outcome"], "error": r["error"]}


def _limit(sw: Sweep, out: Path, extra: list[Case], results: list[dict]) -> dict:
    rows = [limit_row(c, out / c.slug, sw.limit.window_steps, r["outcome"])
            for c, r in zip(extra, results, strict=True)]
    write_csv(out / "limit.csv", LIMIT_COLUMNS, rows)
    best, first_bad = max_trackable(rows)
    return {sw.limit.name: best, "first_untrackable_value": first_bad,
            "limit_grid": limit_values(sw.limit), "limit_table": "limit.csv",
            "limit_definition": "all targets covered at every one of the last "
                                f"{sw.limit.window_steps} of {sw.steps} steps"}


def run_sweep(sw: Sweep, out_root: Path, *, workers: int | None = None,
              distributed: bool = False, progress: bool = True, limit: bool = True) -> dict:
    """Run every case (and the ``[limit]`` grid); write the figures, CSVs and sweep.json."""
    import time

    t0 = time.perf_counter()
    cases, extra = expand(sw), (limit_cases(sw) if limit else [])
    out = Path(out_root) / sw.name
    from covtrack.supervisor import preflight

    preflight.plots()  # before the previous sweep's output is replaced
    if distributed:  # every case is checked before the first one starts
        for c in (*cases, *extra):
            preflight.processes(c.scenario)
    _prepare(out)
    workers = 1 if distributed else max(1, workers or os.cpu_count() or 1)
    jobs = [(c.scenario, out / c.slug, distributed, c.scenario.run.name)
            for c in (*cases, *extra)]
    results = _execute(jobs, workers, progress)
    results, lresults = results[:len(cases)], results[len(cases):]
    pairs = list(zip(cases, results, strict=True))
    write_csv(out / f"{sw.name}.csv", columns(sw),
              [case_row(sw, c, out / c.slug, r["outcome"]) for c, r in pairs])
    write_steps(out / STEPS_TABLE, sw, cases, out)
    summary = {"sweep": sw.name, "source": str(Path(sw.source).resolve()), "base": str(sw.base),
               "sets": list(sw.cli_sets), "key": sw.key,
               "keys": list(sw.keys), "mode": "distributed" if distributed else "centralized",
               "workers": workers, "steps": sw.steps, "metric": sw.metric,
               "settle_tolerance": SETTLE_TOL,
               "replicates": ({"seeds": list(sw.seeds), "keys": list(sw.seed_keys)}
                              if sw.seeds else None),
               "cases": [_case_entry(sw, c, r) for c, r in pairs],
               "figures": [], "table": f"{sw.name}.csv",
               "steps_table": STEPS_TABLE, "interrupted": False, "warnings": []}
    try:  # every case is written: a Ctrl-C now skips the figures, and says how to draw them
        summary["figures"] = figures(sw, out, cases)
    except KeyboardInterrupt:
        summary["interrupted"] = True
        summary["warnings"].append(f"figures not drawn (interrupted): covtrack plot {out}")
    if extra:
        summary.update(_limit(sw, out, extra, lresults))
    summary["wall_time_s"] = time.perf_counter() - t0
    (out / "sweep.json").write_text(json.dumps(strict_json(summary), indent=2, allow_nan=False)
                                    + "\n")
    return summary


def _seeds(text: str) -> tuple[int, ...]:
    """``--seeds 0,1,2`` or ``--seeds 0-4`` (both ends included)."""
    span = re.fullmatch(r"\s*(\d+)\s*-\s*(\d+)\s*", text)
    try:
        if span:
            return tuple(range(int(span[1]), int(span[2]) + 1))
        return tuple(int(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected seeds like 0,1,2 or 0-4, got {text!r}") \
            from None


def _add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("sweep_file", help="a sweep TOML file, or the name of a shipped one "
                   "(scenarios/sweeps/*.toml, e.g. velocity)")
    p.add_argument("--out", default="runs/sweeps", metavar="PATH", help="output root")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help=f"parallel worker processes for centralised cases, 1 to {MAX_WORKERS} "
                        "(default: CPU count)")
    p.add_argument("--distributed", action="store_true",
                   help="run each case as real processes over Zenoh, one case at a time")
    p.add_argument("--steps", type=int, default=None, metavar="N",
                   help="replace the sweep file's steps (default: the file's)")
    p.add_argument("--seeds", type=_seeds, default=None, metavar="LIST",
                   help="replicates: one run per seed and grid point, e.g. 0,1,2 or 0-4; "
                        "replaces replicates.seeds (default: the file's, or none)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario key in every case (repeatable), after sweep.set")
    p.add_argument("--no-limit", action="store_true", help="skip the [limit] grid")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Add ``covtrack sweep`` to the CLI's subparsers."""
    p = subparsers.add_parser(
        "sweep", help="run a parametric study (scenarios/sweeps/*.toml)",
        description="Run a parametric study: every grid point of the sweep file's varied keys, "
        "once per seed of its replicates, centralised in worker processes (or --distributed). "
        "Writes one run directory per case, the figures, <name>.csv, sweep_steps.csv and "
        "sweep.json under OUT/<name>/ (docs/reproduction.md).")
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
    from covtrack.supervisor.shipped import resolve

    _check_args(args)
    sw = load_sweep(resolve(args.sweep_file, "sweeps"), args.steps, tuple(args.overrides),
                    getattr(args, "seeds", None))
    preflight.out_dir(Path(args.out))
    s = run_sweep(sw, Path(args.out), workers=args.workers, distributed=args.distributed,
                  progress=not args.no_progress, limit=not args.no_limit)
    out = Path(args.out) / sw.name
    for row in read_csv(out / s["table"]):
        print(_describe(row))
    if sw.limit is not None and sw.limit.name in s:
        print(f"{sw.limit.name} = {s[sw.limit.name]} ({s['limit_definition']})")
    failed = [c for c in s["cases"] if c["outcome"] != "completed"]
    print(f"{len(s['cases']) - len(failed)}/{len(s['cases'])} cases completed in "
          f"{s['wall_time_s']:.1f} s -> {out}")
    print(f"tables: {out / s['table']} {out / s['steps_table']}")
    print("figures: " + " ".join(str(out / f) for f in s["figures"]))
    if s.get("interrupted"):
        print(f"covtrack: sweep interrupted after its last case (every case is written); "
              f"figures not drawn: covtrack plot {out}", file=sys.stderr)
        return 130
    return 0 if not failed else 1


def _describe(row: dict) -> str:
    """One case: its label, H, sum d, covered n/N, connected, the settle time and outcome."""
    def num(key: str, fmt: str) -> str:
        return format(float(row[key]), fmt) if row[key] not in ("", None) else "n/a"

    seed = f" seed {row['seed']}" if row.get("replicate") not in ("", None) else ""
    link = {"true": "connected", "false": "NOT connected"}.get(row.get("final_connected"), "?")
    return (f"{row['value']:>10}{seed}: H = {num('final_cost_H', '8.3f')} m^4  "
            f"sum d = {num('final_sum_dist_to_center', '7.3f')} m  "
            f"covered {row['final_targets_covered']}/{row['n_targets']}  {link}  "
            f"settle {row['steps_to_settle'] or '-'}  {row['outcome']}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m covtrack.supervisor.study.sweep",
                                     description="covtrack sweep, without the entry point")
    _add_arguments(parser)
    args = parser.parse_args(argv)
    try:
        return cmd_sweep(args)
    except ScenarioError as exc:
        print(f"covtrack: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
