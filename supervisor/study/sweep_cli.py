"""``covtrack sweep``: its flags, their checks, the command and the lines it prints.

``python -m covtrack.supervisor.study.sweep_cli ...`` is ``covtrack sweep ...`` without the
entry point; the sweep itself is ``supervisor.study.sweep.run_sweep``.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

from covtrack.common.scenario.schema import ScenarioError
from covtrack.supervisor.cli_args import set_item
from covtrack.supervisor.study.sweep import (
    LEDGER,
    MAX_WORKERS,
    SweepStopped,
    load_sweep,
    read_csv,
    resume_sweep,
    run_sweep,
)


def parse_seeds(text: str) -> tuple[int, ...]:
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
    p.add_argument("--seeds", type=parse_seeds, default=None, metavar="LIST",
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


def check_args(args) -> None:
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

    check_args(args)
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
    if s.get("interrupted"):
        print(f"covtrack: sweep interrupted after its last case (every case is written); "
              f"figures not drawn: covtrack plot {out}", file=sys.stderr)
        return 130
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
    parser = argparse.ArgumentParser(prog="python -m covtrack.supervisor.study.sweep_cli",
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
