"""``covtrack plot RUN_OR_SWEEP [--format png,pdf,svg]``: re-make a finished run's figures.

A sweep's folder (it holds ``sweep.json``) gets its curves and layouts figures again, drawn from
its cases' run directories into the sweep's own ``plots/`` (``sweep_outputs.replot_sweep``;
the figures ``covtrack sweep`` wrote beside ``sweep.json`` are left as they are).

The figures are drawn again from what the run directory holds (``steps.jsonl``, ``metrics.csv``,
summary.json's ``params``, ``scenario.toml`` for the title) into that run's own ``plots/``,
by the same ``plots.write_plots`` the recorder calls at the end of a run.  A run stopped before
summary.json was written is plotted too: its ``params`` are re-derived from scenario.toml
(``rundir.summary_params``, as the recorder derives them).  matplotlib is imported only when
the command runs (the CLI module is imported by the robot processes too).
"""

from __future__ import annotations

import json
from pathlib import Path

from covtrack.common.scenario.schema import ScenarioError


def add_parser(sub) -> None:
    p = sub.add_parser("plot", help="re-make a finished run's figures into RUN_DIR/plots/, "
                                    "or a sweep's into SWEEP_DIR/plots/")
    p.add_argument("run_dir", metavar="RUN_OR_SWEEP",
                   help="a run directory (runs/<run_id>) or a sweep's folder "
                        "(runs/sweeps/<name>)")
    p.add_argument("--format", dest="formats", default="png", metavar="FMT[,FMT]",
                   help="png, pdf, svg, comma-separated; PNG is always written (default: png)")


def _params(run_dir: Path) -> dict:
    """summary.json's params block, else the same block derived from scenario.toml."""
    try:
        return json.loads((run_dir / "summary.json").read_text(encoding="utf-8"))["params"]
    except (OSError, ValueError, KeyError, TypeError):
        pass
    from covtrack.common.control.lloyd import Params
    from covtrack.common.scenario.schema import load
    from covtrack.supervisor.output.rundir import summary_params

    if not (run_dir / "scenario.toml").is_file():
        raise ScenarioError(f"{run_dir}: not a run directory (no summary.json, no scenario.toml)")
    sc = load(run_dir / "scenario.toml")
    return summary_params(sc, Params.from_scenario(sc))


def replot(run_dir: str | Path, formats="png") -> list[Path]:
    """Write the run's figures again; the paths written (ValueError / ScenarioError if not)."""
    from covtrack.supervisor.output.figure_style import parse_formats

    fmts = parse_formats(formats)
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise ScenarioError(f"{run_dir}: not a run directory (no such directory)")
    if (run_dir / "sweep.json").is_file():  # a sweep's folder: its curves and layouts
        from covtrack.supervisor.study.sweep_outputs import replot_sweep

        return replot_sweep(run_dir, fmts)
    for name in ("steps.jsonl", "metrics.csv"):
        if not (run_dir / name).is_file():
            raise ScenarioError(f"{run_dir}: not a run directory (no {name})")
    from covtrack.supervisor.output.plots import write_plots
    from covtrack.supervisor.output.rundir import read_metrics, read_steps

    steps = read_steps(run_dir)
    if not steps:
        raise ScenarioError(f"{run_dir}: no completed step to plot (steps.jsonl is empty)")
    return write_plots(run_dir, steps, read_metrics(run_dir), _params(run_dir), formats=fmts)


def cmd_plot(args) -> int:
    """The ``plot`` command: print each path written; errors reach cli.main (exit 2)."""
    for path in replot(args.run_dir, args.formats):
        print(path)
    return 0
