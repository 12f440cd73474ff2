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
    REPORT,
    FigureStyle,
    add_legend,
    covered_mask,
    save,
    style_context,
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


def _grid(n: int, lims: tuple, shape: tuple[int, int] | None = None,
          style: FigureStyle = REPORT) -> tuple[int, int, float]:
    """(rows, columns, panel height in inches) for ``n`` panels of the view ``lims``; ``shape``
    (rows, columns) if given and it holds them; at most 2 columns in a narrow figure."""
    dx, dy = lims[1] - lims[0], lims[3] - lims[2]
    if shape is not None and shape[0] * shape[1] >= n:
        nrows, ncols = shape
    else:
        most = 1 if style.narrow and dy >= 0.6 * dx else 2 if style.narrow or dy < 0.6 * dx else 3
        nrows = math.ceil(n / min(n, most))
        ncols = math.ceil(n / nrows)  # balanced: 4 panels are 2 x 2, not 3 + 1
    return nrows, ncols, (style.width_in / ncols - 0.5) * dy / max(dx, 1e-9) + 0.6


def _panel(ax, label: str, rec: dict, params: dict, lims: tuple, font_pt: float) -> int:
    """One case's last step; the number of its uncovered targets."""
    uncovered = draw_layout(ax, rec, params, lims)
    covered = sum(covered_mask(rec, params))
    ax.set_title(f"{label}\n{covered} of {len(rec['targets'])} covered", fontsize=font_pt - 1)
    ax.set_xlim(lims[0], lims[1])
    ax.set_ylim(lims[2], lims[3])
    ax.set_aspect("equal", adjustable="box")
    return uncovered


def shared_handles(rec: dict, params: dict, uncovered: int) -> list:
    """The legend of many layouts: labels without one case's (or step's) s or counts."""
    handles = legend_handles(rec, params, uncovered)
    for h in handles:
        for generic in ("sensing disks", "uncovered targets"):
            if h.get_label().startswith(generic):
                h.set_label(generic)
    return handles


def sweep_layouts_figure(cases: list[tuple[str, Path]], title: str | None = None,
                         shape: tuple[int, int] | None = None, *,
                         style: FigureStyle | None = None, axes=None) -> Figure:
    """The panels of ``plot_sweep_layouts``; ``shape``: (rows, columns), e.g. a two-key grid's
    (values of the first key, values of the second), row by row.  ``axes``: one per case, to
    draw them into (the legend then on the first)."""
    if not cases:
        raise ValueError("no sweep case to plot")
    style = style or REPORT
    data = [(label, *_last_step(Path(run_dir))) for label, run_dir in cases]
    lims = tight_limits(np.vstack([layout_points(rec, p) for _, rec, p in data]))
    given = axes is not None
    if not given:
        nrows, ncols, panel_h = _grid(len(data), lims, shape, style)
        fig = Figure(figsize=(style.width_in, min(9.0, nrows * panel_h + 0.8)),
                     layout="constrained")
        axes = fig.subplots(nrows, ncols, squeeze=False, sharex=True, sharey=True)
    else:
        axes = np.asarray(axes, dtype=object).reshape(-1)
        if len(axes) < len(data):
            raise ValueError(f"axes: {len(data)} needed (one per case), got {len(axes)}")
        axes, fig = axes[:len(data)].reshape(-1, 1), axes[0].figure
    uncovered = [_panel(ax, *case, lims, style.font_pt)
                 for ax, case in zip(axes.flat, data, strict=False)]
    _label_axes(axes, len(data))
    worst = int(np.argmax(uncovered))  # its legend shows the uncovered marker if any case has
    handles = shared_handles(data[worst][1], data[worst][2], uncovered[worst])
    if given:
        axes[0, 0].legend(handles=handles, loc="best", fontsize="x-small")
    else:
        add_legend(fig, handles, below=True, style=style)
    if title:
        fig.suptitle(title)
    return fig


def _label_axes(axes, n: int) -> None:
    """Hide the unused slots; x labels on the lowest panel of each column, y on the first."""
    nrows, ncols = axes.shape
    for ax in axes.flat[n:]:
        ax.set_axis_off()
    for col in range(ncols):  # the lowest panel of each column, above an empty slot or not
        lowest = axes[(n - 1 - col) // ncols, col] if col < n else None
        if lowest is not None:
            lowest.xaxis.set_tick_params(labelbottom=True)
            lowest.set_xlabel("x [m]")
    for ax in axes[:, 0]:
        ax.set_ylabel("y [m]")


def plot_sweep_layouts(out_png: str | Path, cases: list[tuple[str, Path]],
                       title: str | None = None, *, formats=("png",),
                       shape: tuple[int, int] | None = None,
                       style: FigureStyle | None = None) -> list[Path]:
    """Write ``sweep_layouts_figure`` as ``out_png`` (and the extra formats beside it)."""
    style = style or REPORT
    with style_context(style):
        return save(sweep_layouts_figure(cases, title, shape, style=style), out_png, formats)
