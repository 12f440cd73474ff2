"""Figures of a run or a sweep as matplotlib ``Figure`` objects, for papers and notebooks.

    from covtrack import figures
    fig = figures.metrics_figure("runs/base-...")          # a run directory, or a Run
    fig.savefig("metrics.pdf")
    fig = figures.trajectories_figure(run, style="report", width=7)
    fig, ax = plt.subplots(); figures.layout_figure(run, ax=ax, step=10)
    figures.sweep_figure("runs/sweeps/velocity", metric="cost_H")

Every function takes a run (a ``Run`` or anything with a ``.path``, or the path of a run
directory) or a sweep (a ``Sweep``, or the path of a sweep's folder, the one that holds
``sweep.json``), an optional ``ax`` (``axes`` for the figures with panels) to draw into, and
``style``: ``"paper"`` (the default: one column wide, 3.5 in, 8 pt, no titles: the caption says
what a figure shows) or ``"report"`` (7 in, 9 pt, titled with the run and what each figure
shows); ``width`` [in] and ``font_size`` [pt] replace the style's.  Each returns the
``Figure`` (``ax.figure`` when given an ``ax``).  The drawing is the one ``covtrack plot`` and
the end of a run write to ``plots/`` (``supervisor.output.plots``, ``figure_series``,
``sweep_figures``); the data is read with ``supervisor.output.readers``.  A bad argument is a
``ValueError`` naming the parameter.  matplotlib is imported on the first call.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["animate", "diagnostics_figure", "layout_figure", "metrics_figure", "sweep_figure",
           "sweep_layouts_figure", "trajectories_figure"]


def _path(obj) -> Path:
    return Path(getattr(obj, "path", obj))


def _look(style, width, font_size):
    from covtrack.supervisor.output.figure_style import figure_style

    return figure_style(style, width, font_size)


def _run(run) -> tuple[Path, list[dict], list[dict], dict]:
    """(path, step records, metrics rows, params) of a run directory."""
    from covtrack.supervisor.output.figures_cli import run_data
    from covtrack.supervisor.output.readers import run_params

    path = _path(run)
    steps, rows = run_data(path)
    return path, steps, rows, run_params(path)


def _title(path: Path, params: dict, look) -> str | None:
    from covtrack.supervisor.output.figure_titles import run_title

    return run_title(path, params) if look.titles else None


def layout_figure(run, step: int | None = None, *, ax=None, style: str = "paper",
                  width: float | None = None, font_size: float | None = None):
    """The layout of one step (default: the last) as the paper's figures draw it: agents,
    coverage regions, sensing disks, tree links, targets (uncovered ones as orange crosses),
    Q(k) or the area, and φ for method ``importance``."""
    from covtrack.supervisor.output.figure_style import style_context
    from covtrack.supervisor.output.plots import layout_figure as draw

    look = _look(style, width, font_size)
    path, steps, _, params = _run(run)
    if step is None:
        record = steps[-1]
    else:
        found = [r for r in steps if r["step"] == step]
        if not found:
            raise ValueError(f"step: {step!r} is not a recorded step of {path} "
                             f"({steps[0]['step']} to {steps[-1]['step']})")
        record = found[0]
    with style_context(look):
        return draw(record, params, _title(path, params, look), style=look, ax=ax,
                    name="final layout" if record is steps[-1] else "layout")


def trajectories_figure(run, *, ax=None, style: str = "paper", width: float | None = None,
                        font_size: float | None = None):
    """Every agent's path (a colour, line style and marker each) and every target's."""
    from covtrack.supervisor.output.figure_style import style_context
    from covtrack.supervisor.output.plots import trajectories_figure as draw

    look = _look(style, width, font_size)
    path, steps, _, params = _run(run)
    with style_context(look):
        return draw(steps, params, _title(path, params, look), style=look, ax=ax)


def metrics_figure(run, *, axes=None, style: str = "paper", width: float | None = None,
                   font_size: float | None = None):
    """Targets covered, Σ_i |p_i − O| (O: the targets' centre) and H against the step, three
    panels on one step axis; ``axes``: three axes to draw them into."""
    from covtrack.supervisor.output.figure_series import metrics_figure as draw
    from covtrack.supervisor.output.figure_style import style_context

    look = _look(style, width, font_size)
    path, _, rows, params = _run(run)
    with style_context(look):
        return draw(rows, params, _title(path, params, look), style=look, axes=axes)


def diagnostics_figure(run, *, axes=None, style: str = "paper", width: float | None = None,
                       font_size: float | None = None):
    """One panel per recorded metric (docs/outputs.md, ``diagnostics.png``); ``axes``: as many
    axes as panels."""
    from covtrack.supervisor.output.figure_series import diagnostics_figure as draw
    from covtrack.supervisor.output.figure_style import style_context

    look = _look(style, width, font_size)
    path, _, rows, params = _run(run)
    with style_context(look):
        return draw(rows, params, _title(path, params, look), style=look, axes=axes)


def _sweep(sweep):
    from covtrack.supervisor.study.sweep_outputs import finished

    path = _path(sweep)
    if not (path / "sweep.json").is_file():
        raise ValueError(f"sweep: {path} is not a sweep's folder (no sweep.json)")
    return (path, *finished(path))


def sweep_figure(sweep, metric: str | None = None, *, ax=None, style: str = "paper",
                 width: float | None = None, font_size: float | None = None):
    """One curve per grid point of ``metric`` (default: the sweep's own) against the step;
    with replicates the mean and a band of ± one sd, or "identical replicates" when every
    seed gave the same values."""
    from covtrack.supervisor.output.figure_style import style_context
    from covtrack.supervisor.study.sweep_outputs import curve_figure, figure_names

    look = _look(style, width, font_size)
    path, sw, cases = _sweep(sweep)
    if metric is not None and metric not in figure_names(sw):
        from covtrack.supervisor.output.rundir import COLUMNS

        if metric not in COLUMNS or metric == "step":
            raise ValueError(f"metric: {metric!r} is not a metrics.csv column")
    with style_context(look):
        return curve_figure(sw, path, cases, metric, style=look, ax=ax)


def sweep_layouts_figure(sweep, *, axes=None, style: str = "paper", width: float | None = None,
                         font_size: float | None = None):
    """The last step of every grid point (its first replicate) side by side; ``axes``: one per
    grid point."""
    from covtrack.supervisor.output.figure_style import style_context
    from covtrack.supervisor.output.sweep_figures import sweep_layouts_figure as draw
    from covtrack.supervisor.study.sweep_outputs import layout_cases

    look = _look(style, width, font_size)
    path, sw, cases = _sweep(sweep)
    firsts, shape = layout_cases(sw, path, cases)
    with style_context(look):
        return draw(firsts, sw.title if look.titles else None, shape, style=look, axes=axes)


def animate(run, *, max_frames: int | None = None, style: str = "paper",
            width: float | None = None, font_size: float | None = None,
            progress: bool = False) -> list[Path]:
    """Write the run's layout step by step as RUN_DIR/plots/run.gif (and run.mp4 when ffmpeg
    is on PATH), at most ``max_frames`` frames (default 200: every ceil(steps / 200)-th step
    and the last); the paths written (``covtrack plot RUN_DIR --animate``)."""
    from covtrack.supervisor.output.figure_animation import MAX_FRAMES
    from covtrack.supervisor.output.figure_animation import animate as draw

    look = _look(style, width, font_size)
    path, steps, _, params = _run(run)
    return draw(path, steps, params, style=look, progress=progress,
                max_frames=MAX_FRAMES if max_frames is None else max_frames)
