"""``covtrack plot RUN_OR_SWEEP [--format png,pdf,svg] [--style paper|report] [--width IN]
[--animate [--max-frames N]]``: re-make a finished run's or sweep's figures.

A run's figures are drawn again from what the run directory holds (``steps.jsonl``,
``metrics.csv``, summary.json's ``params``, ``scenario.toml`` for the report style's title) into
that run's own ``plots/``, by the same ``plots.write_plots`` the recorder calls at the end of a
run, in the paper style unless ``--style report``: so ``covtrack plot RUN_DIR`` writes the
files the run wrote.  A run stopped before summary.json was written is plotted too: its
``params`` are re-derived from scenario.toml (``readers.run_params``).  ``--animate`` writes
the layout step by step instead, ``plots/run.gif`` (and ``run.mp4`` with ffmpeg;
``figure_animation``).

A sweep's folder (it holds ``sweep.json``) gets its curves and layouts figures again, drawn from
its cases' run directories into ``SWEEP_DIR/plots/``, where ``covtrack sweep`` writes them
(``sweep_outputs.replot_sweep``).

Every file written is printed, one a line.  matplotlib is imported only when the command runs
(the CLI module is imported by the robot processes too).
"""

from __future__ import annotations

import math
from pathlib import Path

from covtrack.common.scenario.schema import ScenarioError

STYLES = ("paper", "report")  # figure_style.STYLES and WIDTH_RANGE_IN below (not imported
# here: figure_style imports matplotlib)


def _width(text: str) -> float:
    import argparse

    try:
        v = float(text)
    except ValueError:
        v = math.nan
    if not (math.isfinite(v) and 1.5 <= v <= 20.0):
        raise argparse.ArgumentTypeError(f"expected a width in inches in [1.5, 20], got {text!r}")
    return v


def _frames(text: str) -> int:
    import argparse

    try:
        v = int(text)
    except ValueError:
        v = 0
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number of frames >= 1, got {text!r}")
    return v


def add_parser(sub) -> None:
    p = sub.add_parser("plot", help="re-make a finished run's figures into RUN_DIR/plots/, "
                                    "or a sweep's into SWEEP_DIR/plots/")
    p.add_argument("run_dir", metavar="RUN_OR_SWEEP",
                   help="a run directory (runs/<run_id>) or a sweep's folder "
                        "(runs/sweeps/<name>)")
    p.add_argument("--format", dest="formats", default="png", metavar="FMT[,FMT]",
                   help="png, pdf, svg, comma-separated; PNG is always written (default: png)")
    p.add_argument("--style", choices=STYLES, default="paper",
                   help="paper: one column wide (3.5 in), no titles; report: 7 in wide, "
                        "titled with the run and what each figure shows (default: paper)")
    p.add_argument("--width", type=_width, default=None, metavar="IN",
                   help="the figures' width in inches (default: the style's, 3.5 or 7)")
    p.add_argument("--animate", action="store_true",
                   help="a run only: write its layout step by step as plots/run.gif (and "
                        "run.mp4 when ffmpeg is on PATH) instead of the figures")
    p.add_argument("--max-frames", type=_frames, default=None, metavar="N",
                   help="--animate: at most N frames, every ceil(steps / N)-th step and the "
                        "last (default: 200)")
    p.add_argument("--no-progress", action="store_true", help="--animate: no progress bar")


def run_data(run_dir: Path) -> tuple[list[dict], list[dict]]:
    """(steps, metrics rows) of a run directory; ScenarioError if it is not one."""
    if not run_dir.is_dir():
        raise ScenarioError(f"{run_dir}: not a run directory (no such directory)")
    for name in ("steps.jsonl", "metrics.csv"):
        if not (run_dir / name).is_file():
            raise ScenarioError(f"{run_dir}: not a run directory (no {name})")
    from covtrack.supervisor.output.readers import read_metrics, read_steps

    steps = read_steps(run_dir)
    if not steps:
        raise ScenarioError(f"{run_dir}: no completed step to plot (steps.jsonl is empty)")
    return steps, read_metrics(run_dir)


def replot(run_dir: str | Path, formats="png", *, style: str = "paper",
           width: float | None = None, animate: bool = False, max_frames: int | None = None,
           progress: bool = False) -> list[Path]:
    """Write the run's (or sweep's) figures again; every path written (ValueError /
    ScenarioError if not).  ``animate``: a run's plots/run.gif (and run.mp4) instead."""
    from covtrack.supervisor.output.figure_style import figure_style, parse_formats

    fmts = parse_formats(formats)
    look = figure_style(style, width)
    run_dir = Path(run_dir)
    if (run_dir / "sweep.json").is_file():  # a sweep's folder: its curves and layouts
        if animate:
            raise ScenarioError(f"--animate: {run_dir} is a sweep's folder; animate one of its "
                                "run directories")
        from covtrack.supervisor.study.sweep_outputs import replot_sweep

        return replot_sweep(run_dir, fmts, style=look)
    if max_frames is not None and not animate:
        raise ScenarioError("--max-frames: only with --animate")
    steps, rows = run_data(run_dir)
    from covtrack.supervisor.output.readers import run_params

    params = run_params(run_dir)
    if animate:
        from covtrack.supervisor.output.figure_animation import MAX_FRAMES
        from covtrack.supervisor.output.figure_animation import animate as draw

        return draw(run_dir, steps, params, style=look, progress=progress,
                    max_frames=MAX_FRAMES if max_frames is None else max_frames)
    from covtrack.supervisor.output.plots import write_plots

    return write_plots(run_dir, steps, rows, params, formats=fmts, style=look)


def cmd_plot(args) -> int:
    """The ``plot`` command: print each path written; errors reach cli.main (exit 2)."""
    for path in replot(args.run_dir, args.formats, style=args.style, width=args.width,
                       animate=args.animate, max_frames=args.max_frames,
                       progress=not args.no_progress):
        print(path)
    return 0
