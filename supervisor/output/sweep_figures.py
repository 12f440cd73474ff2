"""A sweep's final layouts side by side: one panel per case, as the paper's Figs. 9, 11, 14
(Tardós et al. 2018) show the last step of every parameter value.

``plot_sweep_layouts(out_png, cases, title)``: ``cases`` is a list of (legend label, run
directory); each panel is that run's last step drawn by ``plots.draw_layout`` (its own s, Q(k)
and uncovered targets), titled with the label and the targets covered.  Every panel has the same
limits (the union of the cases' views plus a margin) and equal axes, so the cases compare at a
glance; one legend serves them all.  The curves of a sweep stay ``figure_series.plot_sweep``
(pass ``values=`` for a sequential colormap over ordered values).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from covtrack.supervisor.output.figure_style import (
    WIDTH_IN,
    add_legend,
    covered_mask,
    paper_style,
    save,
    tight_limits,
)
from covtrack.supervisor.output.plots import draw_layout, layout_points, legend_handles
from covtrack.supervisor.output.rundir import read_steps


def _last_step(run_dir: Path) -> tuple[dict, dict]:
    """(last step record, summary params) of one case's run directory."""
    steps = read_steps(run_dir)
    if not steps:
        raise ValueError(f"{run_dir}: no completed step to plot")
    summary = json.loads((Path(run_dir) / "summary.json").read_text(encoding="utf-8"))
    return steps[-1], summary["params"]


def _grid(n: int, lims: tuple, shape: tuple[int, int] | None = None) -> tuple[int, int, float]:
    """(rows, columns, panel height in inches) for ``n`` panels of the view ``lims``; ``shape``
    (rows, columns) if given and it holds them."""
    dx, dy = lims[1] - lims[0], lims[3] - lims[2]
    if shape is not None and shape[0] * shape[1] >= n:
        nrows, ncols = shape
    else:
        nrows = math.ceil(n / min(n, 2 if dy < 0.6 * dx else 3))
        ncols = math.ceil(n / nrows)  # balanced: 4 panels are 2 x 2, not 3 + 1
    return nrows, ncols, (WIDTH_IN / ncols - 0.5) * dy / max(dx, 1e-9) + 0.6


def _panel(ax, label: str, rec: dict, params: dict, lims: tuple) -> int:
    """One case's last step; the number of its uncovered targets."""
    uncovered = draw_layout(ax, rec, params, lims)
    covered = sum(covered_mask(rec, params))
    ax.set_title(f"{label}\n{covered} of {len(rec['targets'])} covered", fontsize=8)
    ax.set_xlim(lims[0], lims[1])
    ax.set_ylim(lims[2], lims[3])
    ax.set_aspect("equal", adjustable="box")
    return uncovered


def _shared_legend(fig: Figure, rec: dict, params: dict, uncovered: int) -> None:
    """One legend for every panel: labels without one case's s or counts."""
    handles = legend_handles(rec, params, uncovered)
    for h in handles:
        for generic in ("sensing disks", "uncovered targets"):
            if h.get_label().startswith(generic):
                h.set_label(generic)
    add_legend(fig, handles, below=True)


def sweep_layouts_figure(cases: list[tuple[str, Path]], title: str | None = None,
                         shape: tuple[int, int] | None = None) -> Figure:
    """The panels of ``plot_sweep_layouts``; ``shape``: (rows, columns), e.g. a two-key grid's
    (values of the first key, values of the second), row by row."""
    if not cases:
        raise ValueError("no sweep case to plot")
    data = [(label, *_last_step(Path(run_dir))) for label, run_dir in cases]
    lims = tight_limits(np.vstack([layout_points(rec, p) for _, rec, p in data]))
    nrows, ncols, panel_h = _grid(len(data), lims, shape)
    fig = Figure(figsize=(WIDTH_IN, min(9.0, nrows * panel_h + 0.8)), layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False, sharex=True, sharey=True)
    uncovered = [_panel(ax, *case, lims) for ax, case in zip(axes.flat, data, strict=False)]
    for ax in axes.flat[len(data):]:
        ax.set_axis_off()
    for col in range(ncols):  # the lowest panel of each column, above an empty slot or not
        lowest = axes[(len(data) - 1 - col) // ncols, col] if col < len(data) else None
        if lowest is not None:
            lowest.xaxis.set_tick_params(labelbottom=True)
            lowest.set_xlabel("x [m]")
    for ax in axes[:, 0]:
        ax.set_ylabel("y [m]")
    worst = int(np.argmax(uncovered))  # its legend shows the uncovered marker if any case has
    _shared_legend(fig, data[worst][1], data[worst][2], uncovered[worst])
    if title:
        fig.suptitle(title)
    return fig


def plot_sweep_layouts(out_png: str | Path, cases: list[tuple[str, Path]],
                       title: str | None = None, *, formats=("png",),
                       shape: tuple[int, int] | None = None) -> list[Path]:
    """Write ``sweep_layouts_figure`` as ``out_png`` (and the extra formats beside it)."""
    with paper_style():
        return save(sweep_layouts_figure(cases, title, shape), out_png, formats)
