"""The ``covtrack`` command line (the only place argparse is used)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from common.scenario import ScenarioError, load


def _add_run(sub) -> None:
    p = sub.add_parser("run", help="run a scenario (distributed by default)")
    p.add_argument("scenario", help="scenario TOML file (see scenarios/)")
    p.add_argument("--centralized", action="store_true", help="run in one process (reference)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario key, e.g. --set agents.sensing_radius_m=2.5")
    p.add_argument("--out", default="runs", help="parent folder of run directories")
    p.add_argument("--run-id", default=None, help="run directory name (default: name-time-hex)")
    p.add_argument("--rerun", default="file", choices=["file", "spawn", "serve", "connect", "off"],
                   help="where the Rerun recording goes (default: recording.rrd in the run)")
    p.add_argument("--rerun-connect", default=None, metavar="URL", help="viewer URL for connect")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def _add_compare(sub) -> None:
    p = sub.add_parser("compare", help="compare two run directories step by step")
    p.add_argument("run_a")
    p.add_argument("run_b")
    p.add_argument("--tol", type=float, default=1e-9, help="position tolerance [m]")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="covtrack", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    _add_run(sub)
    _add_compare(sub)
    return parser


def cmd_run(args) -> int:
    from supervisor.rundir import new_run_id

    sc = load(args.scenario, args.overrides)
    run_id = args.run_id or new_run_id(sc.run.name)
    out = Path(args.out) / run_id
    if not args.centralized:
        raise ScenarioError("distributed mode is not built yet; use --centralized")
    from supervisor.central import run_centralized

    summary = run_centralized(sc, out, rerun=args.rerun, rerun_url=args.rerun_connect,
                              progress=not args.no_progress)
    print(f"{summary['outcome']}: {summary['steps_completed']} steps -> {out}")
    return 0 if summary["outcome"] == "completed" else 1


def cmd_compare(args) -> int:
    from supervisor.compare import compare_runs

    diffs = compare_runs(Path(args.run_a), Path(args.run_b), args.tol)
    for d in diffs[:50]:
        print(d)
    if len(diffs) > 50:
        print(f"... {len(diffs) - 50} more differences")
    print("equal" if not diffs else f"{len(diffs)} differences")
    return 0 if not diffs else 1


COMMANDS = {"run": cmd_run, "compare": cmd_compare}


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return COMMANDS[args.command](args)
    except ScenarioError as exc:
        print(f"covtrack: error: {exc}", file=sys.stderr)
        return 2
    except FileNotFoundError as exc:
        print(f"covtrack: error: {exc.filename}: no such file", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
