"""Parametric studies (Tardós et al. 2018, Sec. 5, Figs. 9-17): ``covtrack sweep SWEEP.toml``.

A sweep file names a base scenario, the keys to vary with their values (one key, or several as a
product grid; plus keys linked to them, ``r = 2 s``), optionally replicates over a list of seeds
(``run.seed``, ``faults.seed``), the steps and the metric to plot (``sweep_spec``).  Every grid
point and seed becomes one case (``sweep_cases``): the base scenario with ``--set`` overrides,
run centralised in a pool of ``spawn``-ed worker processes, or with ``--distributed`` as real
processes, one case after the other; with ``--dask`` on a Dask cluster (``sweep_exec``,
``sweep_dask``).  ``<out>/<name>/`` gets one run directory per case, the figures,
``<name>.csv`` (one row per case; ``sweep_table``), ``sweep_steps.csv`` (one row per case and
step), the ledger ``sweep_ledger.jsonl`` that ``--resume`` reads (``sweep_ledger``),
``sweep.json``, and with ``[limit]`` the trackable limit (``sweep_outputs``;
``docs/reproduction.md`` has the format and the outputs, ``docs/studies.md`` the executors).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import sys
from pathlib import Path

from covtrack.common.scenario.schema import ScenarioError
from covtrack.supervisor.cli_args import set_item
from covtrack.supervisor.output.tidy import strict_json
from covtrack.supervisor.study.sweep_cases import (  # noqa: F401 - the sweep's public interface
    Case,
    block_layout,
    expand,
    limit_cases,
    limit_values,
)
from covtrack.supervisor.study.sweep_cases import near_base as _near_base  # noqa: F401
from covtrack.supervisor.study.sweep_exec import (
    Job,
    LocalExecutor,
    SweepStopped,
    run_case,  # noqa: F401
    run_jobs,
)
from covtrack.supervisor.study.sweep_ledger import (
    LEDGER,
    Ledger,
    check_same,
    clear_unfinished,
    header,
)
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
from covtrack.supervisor.study.sweep_table import PARQUET_ROWS, column_types, write_parquet

MARKER, MAX_WORKERS = ".covtrack-sweep", 256  # the sweep folder's marker file; --workers at most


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
            "overrides": list(c.overrides), "outcome": r["outcome"], "error": r["error"],
            "executor": r["executor"], "worker": r["worker"], "attempts": r["attempts"]}


def _failure(sw: Sweep, c: Case, r: dict) -> dict:
    return {"case": c.slug, "values": dict(zip(sw.keys, c.values, strict=True)),
            "seed": c.seed, "outcome": r["outcome"], "error": r["error"],
            "attempts": r["attempts"]}


def _limit(sw: Sweep, out: Path, extra: list[Case], results: list[dict]) -> dict:
    rows = [limit_row(c, out / c.slug, sw.limit.window_steps, r["outcome"])
            for c, r in zip(extra, results, strict=True)]
    write_csv(out / "limit.csv", LIMIT_COLUMNS, rows)
    best, first_bad = max_trackable(rows)
    return {sw.limit.name: best, "limit_name": sw.limit.name, "first_untrackable_value": first_bad,
            "limit_grid": limit_values(sw.limit), "limit_table": "limit.csv",
            "limit_definition": "all targets covered at every one of the last "
                                f"{sw.limit.window_steps} of {sw.steps} steps"}


def _executor(dask, workers: int | None, distributed: bool):
    """The local pool (or this process), or a checked Dask cluster (before anything is
    written)."""
    if dask is None:
        return LocalExecutor(1 if distributed else max(1, workers or os.cpu_count() or 1))
    from covtrack.supervisor.study.sweep_dask import connect

    return connect(dask, workers or os.cpu_count() or 1)


def _start(sw: Sweep, out: Path, todo: list[Case], head: dict, resume: bool) -> tuple:
    """(the ledger, the cases still to run): a new sweep folder, or the resumed one's."""
    if not resume:
        _prepare(out)
        return Ledger.create(out, head), todo
    ledger = Ledger.read(out)
    check_same(ledger, head)
    left = [c for c in todo if c.slug not in ledger.done]
    clear_unfinished(out, [c.slug for c in left])
    return ledger, left


def run_sweep(sw: Sweep, out_root: Path, *, workers: int | None = None,
              distributed: bool = False, progress: bool = True, limit: bool = True,
              dask=None, resume: bool = False) -> dict:
    """Run every case (and the ``[limit]`` grid); write the figures, CSVs and sweep.json.

    ``dask``: None (the local pool of ``workers`` processes), a scheduler address, "local"
    (a LocalCluster of ``workers`` processes) or a ``distributed.Client``.  ``resume``:
    continue the interrupted sweep in ``out_root/<name>`` (its finished cases are kept).
    A failed case is in sweep.json's ``failed``; an interrupted sweep raises ``SweepStopped``.
    """
    import time

    t0 = time.perf_counter()
    cases, extra = expand(sw), (limit_cases(sw) if limit else [])
    out = Path(out_root) / sw.name
    from covtrack.supervisor import preflight

    preflight.plots()  # before the previous sweep's output is replaced
    if distributed and dask is None:  # every case is checked before the first one starts
        for c in (*cases, *extra):
            preflight.processes(c.scenario)
    notes = _replicate_notes(sw, cases, distributed)
    every = [*cases, *extra]
    head = header(sw, every, distributed=distributed, limit=limit)
    executor = _executor(dask, workers, distributed)
    if progress and dask is not None:
        d = executor.describe()
        print(f"dask: {d['workers']} worker(s) on {d['scheduler']}", file=sys.stderr)
    try:
        ledger, todo = _start(sw, out, every, head, resume)
        if progress and resume:
            print(f"resume: {len(every) - len(todo)}/{len(every)} cases finished before, "
                  f"{len(todo)} to run", file=sys.stderr)
        jobs = [Job(n, c, out / c.slug, distributed) for n, c in enumerate(todo)]
        run_jobs(executor, jobs, ledger, out, total=len(every), progress=progress)
        ran_on = executor.describe()
    finally:
        executor.close()
    return _write_outputs(sw, out, cases, extra, ledger, ran_on, distributed=distributed,
                          t0=t0, notes=notes)


def _write_outputs(sw: Sweep, out: Path, cases: list[Case], extra: list[Case], ledger: Ledger,
                   ran_on: dict, *, distributed: bool, t0: float, notes: list[str]) -> dict:
    import time

    results = [ledger.done[c.slug] for c in cases]
    pairs = list(zip(cases, results, strict=True))
    cols = columns(sw)
    rows = [case_row(sw, c, out / c.slug, r["outcome"]) for c, r in pairs]
    write_csv(out / f"{sw.name}.csv", cols, rows)
    n_steps = write_steps(out / STEPS_TABLE, sw, cases, out)
    parquet = None
    if len(rows) >= PARQUET_ROWS:
        types = column_types(cols, {a.key: list(a.values) for a in sw.axes})
        if write_parquet(out / f"{sw.name}.parquet", cols, rows, types):
            parquet = f"{sw.name}.parquet"
        else:
            print(f"covtrack: {len(rows)} rows, but no {sw.name}.parquet: pyarrow is not "
                  "installed (pip install 'covtrack[dask]')", file=sys.stderr)
    failed = [_failure(sw, c, ledger.done[c.slug]) for c in (*cases, *extra)
              if ledger.done[c.slug]["outcome"] != "completed"]
    summary = {"sweep": sw.name, "source": str(Path(sw.source).resolve()), "base": str(sw.base),
               "sets": list(sw.cli_sets), "key": sw.key,
               "keys": list(sw.keys), "mode": "distributed" if distributed else "centralized",
               "workers": ran_on["workers"], "executor": ran_on, "steps": sw.steps,
               "metric": sw.metric, "settle_tolerance": SETTLE_TOL,
               "replicates": ({"seeds": list(sw.seeds), "keys": list(sw.seed_keys)}
                              if sw.seeds else None),
               "cases": [_case_entry(sw, c, r) for c, r in pairs],
               "failed": failed,
               "figures": figures(sw, out, cases), "table": f"{sw.name}.csv",
               "table_parquet": parquet, "steps_table": STEPS_TABLE,
               "steps_table_rows": n_steps, "ledger": LEDGER, "warnings": notes}
    if extra:
        summary.update(_limit(sw, out, extra, [ledger.done[c.slug] for c in extra]))
    summary["wall_time_s"] = time.perf_counter() - t0
    (out / "sweep.json").write_text(json.dumps(strict_json(summary), indent=2, allow_nan=False)
                                    + "\n")
    return summary


def _replicate_notes(sw: Sweep, cases: list[Case], distributed: bool) -> list[str]:
    """The warning (printed, and for sweep.json) of replicates whose seeds reach no draw."""
    from covtrack.supervisor.run.noops import announce, replicates_warning, seeds_reach_nothing

    if len(sw.seeds) < 2 or not seeds_reach_nothing([c.scenario for c in cases], sw.seed_keys,
                                                    distributed):
        return []
    notes = [replicates_warning(len(sw.seeds), sw.seed_keys)]
    announce(notes)
    return notes


def resume_sweep(sweep_dir: str | Path, **kwargs) -> dict:
    """``covtrack sweep --resume SWEEP_DIR``: the sweep its ledger names, continued
    (``run_sweep``'s keyword arguments: ``workers``, ``dask``, ``progress``)."""
    sweep_dir = Path(sweep_dir)
    head = Ledger.read(sweep_dir).head
    sw = load_sweep(head["source"], head["steps"], tuple(head["sets"]),
                    None if head["seeds"] is None else tuple(head["seeds"]))
    if sw.name != sweep_dir.name:
        raise ScenarioError(f"{sweep_dir}: the sweep {sw.name!r} writes into a folder of that "
                            "name; rename the folder back to resume it")
    return run_sweep(sw, sweep_dir.parent, distributed=head["mode"] == "distributed",
                     limit=head["limit"], resume=True, **kwargs)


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
    p.add_argument("sweep_file", nargs="?", default=None,
                   help="a sweep TOML file, or the name of a shipped one "
                   "(scenarios/sweeps/*.toml, e.g. velocity); not with --resume")
    p.add_argument("--out", default="runs/sweeps", metavar="PATH", help="output root")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help=f"parallel worker processes for centralised cases, 1 to {MAX_WORKERS} "
                        "(default: CPU count); with --dask local: the cluster's workers")
    p.add_argument("--dask", default=None, metavar="ADDRESS",
                   help="run the cases on a dask.distributed cluster: a scheduler "
                        "(tcp://HOST:8786) or local (a LocalCluster of --workers processes "
                        "on 127.0.0.1); needs pip install 'covtrack[dask]' (docs/studies.md)")
    p.add_argument("--resume", default=None, metavar="DIR",
                   help="continue the interrupted sweep in DIR (OUT/<name>): its finished "
                        "cases are kept, the others run (with --dask, --workers, "
                        "--no-progress only)")
    p.add_argument("--distributed", action="store_true",
                   help="run each case as real processes over Zenoh, one case at a time")
    p.add_argument("--steps", type=int, default=None, metavar="N",
                   help="replace the sweep file's steps (default: the file's)")
    p.add_argument("--seeds", type=_seeds, default=None, metavar="LIST",
                   help="replicates: one run per seed and grid point, e.g. 0,1,2 or 0-4; "
                        "replaces replicates.seeds (default: the file's, or none)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   type=set_item,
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

    if (args.sweep_file is None) == (args.resume is None):
        raise UsageError("covtrack sweep: give a sweep file, or --resume SWEEP_DIR (not both)"
                         if args.resume else "covtrack sweep: a sweep file is required")
    if args.resume is not None:
        given = [f for f, on in (("--out", args.out != "runs/sweeps"),
                                 ("--distributed", args.distributed),
                                 ("--steps", args.steps is not None),
                                 ("--seeds", args.seeds is not None),
                                 ("--set", bool(args.overrides)), ("--no-limit", args.no_limit))
                 if on]
        if given:
            raise UsageError(f"{given[0]}: a resumed sweep keeps the settings it was started "
                             f"with ({Path(args.resume) / LEDGER})")
    if args.dask is not None and args.workers is not None and args.dask != "local":
        raise UsageError(f"--workers: the workers of the scheduler {args.dask} run the cases "
                         f"(--workers sizes --dask local), got --workers {args.workers}")
    if args.workers is not None:
        if args.distributed and args.dask is None:
            raise UsageError(f"--workers: --distributed runs one case at a time, got "
                             f"--workers {args.workers}")
        if not 1 <= args.workers <= MAX_WORKERS:
            raise UsageError(f"--workers: must be in [1, {MAX_WORKERS}], got {args.workers}")


def cmd_sweep(args) -> int:
    from covtrack.supervisor import preflight
    from covtrack.supervisor.shipped import resolve

    _check_args(args)
    progress = not args.no_progress
    try:
        if args.resume is not None:
            out = Path(args.resume)
            s = resume_sweep(out, workers=args.workers, dask=args.dask, progress=progress)
        else:
            sw = load_sweep(resolve(args.sweep_file, "sweeps"), args.steps,
                            tuple(args.overrides), getattr(args, "seeds", None))
            preflight.out_dir(Path(args.out))
            out = Path(args.out) / sw.name
            s = run_sweep(sw, Path(args.out), workers=args.workers,
                          distributed=args.distributed, progress=progress,
                          limit=not args.no_limit, dask=args.dask)
    except SweepStopped as exc:
        print(f"covtrack: {'' if exc.interrupted else 'error: '}{exc}", file=sys.stderr)
        return 130 if exc.interrupted else 1
    _report(s, out)
    return 0 if not s["failed"] else 1


def _report(s: dict, out: Path) -> None:
    """The cases, the limit, the failures (stderr) and where everything is."""
    for row in read_csv(out / s["table"]):
        print(_describe(row))
    if s.get("limit_name"):
        print(f"{s['limit_name']} = {s[s['limit_name']]} ({s['limit_definition']})")
    for f in s["failed"]:
        what = ", ".join(f"{k} = {v!r}" for k, v in f["values"].items())
        print(f"covtrack: case {f['case']} ({what}, seed {f['seed']}) {f['outcome']} after "
              f"{f['attempts']} attempt(s): {f['error']}", file=sys.stderr)
    n = len(s["cases"])
    failed = sum(c["outcome"] != "completed" for c in s["cases"])
    print(f"{n - failed}/{n} cases completed in {s['wall_time_s']:.1f} s -> {out}")
    tables = [s["table"], s["steps_table"], *([s["table_parquet"]] if s["table_parquet"] else [])]
    print("tables: " + " ".join(str(out / t) for t in tables))
    print("figures: " + " ".join(str(out / f) for f in s["figures"]))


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
