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

import json
import os
import shutil
import sys
from pathlib import Path

from covtrack.common.scenario.schema import ScenarioError
from covtrack.supervisor.output.tidy import strict_json
from covtrack.supervisor.study.sweep_cases import (  # noqa: F401 - the sweep's public interface
    Case,
    block_layout,
    expand,
    limit_cases,
    limit_values,
)
from covtrack.supervisor.study.sweep_cases import near_base as _near_base  # noqa: F401
from covtrack.supervisor.study.sweep_curves import figures
from covtrack.supervisor.study.sweep_exec import (
    Job,
    LocalExecutor,
    SweepStopped,  # noqa: F401 - raised by run_sweep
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
    parquet = _parquet(sw, out, cols, rows)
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
               "failed": failed, "figures": [], "table": f"{sw.name}.csv",
               "table_parquet": parquet, "steps_table": STEPS_TABLE,
               "steps_table_rows": n_steps, "ledger": LEDGER, "interrupted": False,
               "warnings": list(notes)}
    try:  # every case is written: a Ctrl-C now skips the figures, and says how to draw them
        summary["figures"] = figures(sw, out, cases)
    except KeyboardInterrupt:
        summary["interrupted"] = True
        summary["warnings"].append(f"figures not drawn (interrupted): covtrack plot {out}")
    if extra:
        summary.update(_limit(sw, out, extra, [ledger.done[c.slug] for c in extra]))
    summary["wall_time_s"] = time.perf_counter() - t0
    (out / "sweep.json").write_text(json.dumps(strict_json(summary), indent=2, allow_nan=False)
                                    + "\n")
    return summary


def _parquet(sw: Sweep, out: Path, cols: tuple, rows: list[dict]) -> str | None:
    """The table's Parquet copy for ``PARQUET_ROWS`` rows or more (its file name), else None."""
    if len(rows) < PARQUET_ROWS:
        return None
    types = column_types(cols, {a.key: list(a.values) for a in sw.axes})
    if write_parquet(out / f"{sw.name}.parquet", cols, rows, types):
        return f"{sw.name}.parquet"
    print(f"covtrack: {len(rows)} rows, but no {sw.name}.parquet: pyarrow is not "
          "installed (pip install 'covtrack[dask]')", file=sys.stderr)
    return None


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
