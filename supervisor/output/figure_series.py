"""Figures of values against the step: a run's metrics and diagnostics, and a sweep's curves.

- ``metrics_figure``: the three quantities of the paper's Sec. 5 (``common.metrics``) stacked on
  one step axis: the targets covered (0 to the number of targets, which is drawn dashed), the
  sum of the agents' distances to O, the targets' centre (the mean of their positions o_j(k),
  paper Eq. (13)), and the coverage cost H.
- ``diagnostics_figure``: one panel per metric of ``PLOT_METRICS`` present in the rows, its
  quantity and unit as the y-label (``common.metrics``: H = Σ_i ∫_{V_i∩Q} min(|q−p_i|², s²) φ(q)
  dq is a squared distance integrated over an area, m²·m² = m⁴ with φ unit-free (φ = 1, or the
  importance function Σ_j exp(−|q−o_j|²/(2σ²))); distances in m; counts unit-free with integer
  ticks); the ``connected`` panel (the true r-disk graph of the true positions, the paper's
  guarantee) is a no / yes step line.
- ``sweep_figure``: one curve per parameter value (the parametric studies, Tardós et al. 2018,
  Figs. 9-14), with an optional band per curve (mean ± sd over a sweep's replicates).

Each takes a ``FigureStyle`` (``figure_style``; default: the report style) and draws into a
new figure or into the axes it is given.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from covtrack.supervisor.output.figure_style import (
    REPORT,
    TARGET_GRAY,
    FigureStyle,
    save,
    style_context,
    sweep_colors,
)

CENTRE_LABEL = "Σᵢ‖pᵢ − O‖ [m]\nO: targets' centre"  # O: mean of o_j(k), paper Eq. (13)
METRICS_PANELS = {  # metrics_figure: the paper's three quantities, two lines each at most
    "targets_covered": "targets\ncovered",
    "sum_dist_to_center": CENTRE_LABEL,
    "cost_H": "coverage\ncost H [m⁴]",
}
PLOT_METRICS = {
    "cost_H": "cost H [m⁴]",
    "sum_dist_to_center": CENTRE_LABEL,  # a panel is under 2 in high
    "mean_dist_to_center": "mean ‖pᵢ − O‖ [m]",
    "targets_covered": "targets covered",
    "connected": "true r-disk graph connected",
    "mst_length": "MST length [m]",
    "min_agent_spacing": "min agent spacing [m]",
    "max_tree_link_ratio": "longest tree link / r",
    "tree_components": "parts of the kept tree",
    "beacons_missing": "beacons missing",
    "beacons_stale": "stale beacons used",
    "divergence_m": "distance to the reliable run [m]",
}
COUNT_METRICS = frozenset({"targets_covered", "tree_components", "beacons_missing",
                           "beacons_stale"})
FLAGS = {True: 1.0, False: 0.0, "true": 1.0, "false": 0.0}  # ``connected``, as typed or as read


def _number(v) -> float:
    return FLAGS[v] if isinstance(v, bool | str) and v in FLAGS else float(v)


def _series(rows: list[dict], name: str) -> tuple[np.ndarray, np.ndarray]:
    """(steps, values) of one metric; rows may hold numbers or strings (from metrics.csv)."""
    xs, ys = [], []
    for n, row in enumerate(rows):
        try:
            y = _number(row[name])
        except (KeyError, TypeError, ValueError):
            continue
        if math.isfinite(y):
            xs.append(float(row.get("step", n)))
            ys.append(y)
    return np.asarray(xs), np.asarray(ys)


def _panel(ax, m: str, x: np.ndarray, y: np.ndarray, n_targets: int | None,
           label: str | None = None) -> None:
    ax.plot(x, y, "-", color="C0", lw=1.3)
    ax.set_ylabel(label or PLOT_METRICS[m])
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    if m in COUNT_METRICS:
        ax.yaxis.set_major_locator(MaxNLocator(integer=True))
        if len(y) and y.min() == y.max():  # a constant count: whole ticks around it
            ax.set_ylim(y.min() - 1.0, y.max() + 1.0)
    if m == "connected":  # a flag: 0 / 1 only (the paper's guarantee is 1 at every step)
        ax.set_yticks([0.0, 1.0], ["no", "yes"])
        ax.set_ylim(-0.15, 1.15)
    if m == "targets_covered" and n_targets:
        ax.axhline(n_targets, color=TARGET_GRAY, ls="--", lw=0.8)
        ax.set_ylim(-0.05 * n_targets, 1.08 * n_targets)
    ax.grid(alpha=0.3)


def _axes_grid(axes, n: int, shape: tuple[int, int], fig_size: tuple[float, float], **kw):
    """(figure, 2-D array of axes): new ones of ``shape``, or the ``n`` or more given."""
    if axes is None:
        fig = Figure(figsize=fig_size, layout="constrained")
        return fig, fig.subplots(*shape, squeeze=False, **kw)
    given = np.asarray(axes, dtype=object).reshape(-1)
    if len(given) < n:
        raise ValueError(f"axes: {n} needed, got {len(given)}")
    return given[0].figure, given[:n].reshape(n, 1)


def metrics_figure(rows: list[dict], params: dict | None = None, title: str | None = None, *,
                   style: FigureStyle | None = None, axes=None) -> Figure:
    """Targets covered, Σ_i |p_i − O| and H against the step, stacked on one step axis (the
    step on x of the bottom panel); ``axes``: three axes to draw them into."""
    style = style or REPORT
    n_targets = (params or {}).get("n_targets")
    panel_h = 1.15 if style.narrow else 1.45  # room for a two-line label
    fig, grid = _axes_grid(axes, 3, (3, 1), (style.width_in, 0.45 + 3 * panel_h), sharex=True)
    for ax, (m, label) in zip(grid[:, 0], METRICS_PANELS.items(), strict=True):
        _panel(ax, m, *_series(rows, m), n_targets, label)
        if not len(_series(rows, m)[0]):
            ax.text(0.5, 0.5, "not recorded", ha="center", va="center", transform=ax.transAxes)
    if n_targets:
        grid[0, 0].set_ylabel(f"targets\ncovered (of {n_targets})")
    grid[-1, 0].set_xlabel("step")
    fig.align_ylabels(grid[:, 0])
    if title:
        fig.suptitle(title)
    return fig


def diagnostics_figure(rows: list[dict], params: dict | None = None, title: str | None = None,
                       *, style: FigureStyle | None = None, axes=None) -> Figure:
    """Every metric panel (2 columns), the step on x of the bottom panel of each column;
    ``axes``: as many axes as panels, to draw them into.  A page of diagnostics, not a figure
    for a column: at least the report style's width (7 in), whatever the style."""
    style = style or REPORT
    series = {m: _series(rows, m) for m in PLOT_METRICS}
    present = [m for m, (x, _) in series.items() if len(x)]
    ncols = 2 if len(present) > 1 else 1
    nrows = max(1, math.ceil(len(present) / ncols))
    fig, axes = _axes_grid(axes, max(1, len(present)), (nrows, ncols),
                           (max(style.width_in, REPORT.width_in), 0.5 + 1.95 * nrows))
    nrows, ncols = axes.shape
    n_targets = (params or {}).get("n_targets")
    for n, m in enumerate(present):
        _panel(axes.flat[n], m, *series[m], n_targets)
    for col in range(ncols):
        used = [axes[row, col] for row in range(nrows) if row * ncols + col < len(present)]
        if used:
            used[-1].set_xlabel("step")
    for ax in axes.flat[len(present):]:
        ax.set_axis_off()
    if not present:
        axes.flat[0].text(0.5, 0.5, "no metrics recorded", ha="center", va="center")
    if title:
        fig.suptitle(title)
    return fig


def plot_metrics(out_png: Path, rows: list[dict], params: dict | None = None, *,
                 title: str | None = None, formats=("png",),
                 style: FigureStyle | None = None) -> list[Path]:
    """``metrics_figure`` written as ``out_png`` (and the extra formats beside it)."""
    style = style or REPORT
    with style_context(style):
        return save(metrics_figure(rows, params, title, style=style), out_png, formats)


def plot_diagnostics(out_png: Path, rows: list[dict], params: dict | None = None, *,
                     title: str | None = None, formats=("png",),
                     style: FigureStyle | None = None) -> list[Path]:
    """``diagnostics_figure`` written as ``out_png`` (and the extra formats beside it)."""
    style = style or REPORT
    with style_context(style):
        return save(diagnostics_figure(rows, params, title, style=style), out_png, formats)


def _curve(ax, ys, sd, color, style: str, label: str) -> None:
    """One curve and, where ``sd`` is finite, its band of ± sd."""
    x, y = np.arange(len(ys)), np.asarray(ys, dtype=float)
    ax.plot(x, y, style, color=color, lw=1.3, label=label)
    if sd is not None and np.isfinite(sd).any():
        sd = np.asarray(sd, dtype=float)
        ax.fill_between(x, y - sd, y + sd, color=color, alpha=0.2, lw=0)


def _axes_style(ax, ylabel: str | None) -> None:
    ax.set_xlabel("step")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    if ylabel:
        ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)


def sweep_figure(series: dict[str, list[float]], ylabel: str, title: str | None, *,
                 values: list | None = None, spread: dict[str, list[float]] | None = None,
                 styles: dict[str, str] | None = None,
                 panels: dict[str, tuple[str, str]] | None = None,
                 style: FigureStyle | None = None, ax=None, note: str | None = None) -> Figure:
    """One curve per parameter value (key = legend label), the step on x.

    ``values``: the swept values, one per series in order; numbers get a sequential colormap
    (``figure_style.sweep_colors``), else (or without them) tab10 colours.  ``spread``: per
    label, a standard deviation per step, drawn as a band of ± that around the curve (NaN: no
    band there).  ``styles``: per label, a matplotlib line style (a grid's second key).
    ``panels``: per label, (panel title, curve label): a grid drawn as one panel per value of
    its other keys (``styles`` unused), so that the bands of 18 curves do not pile up in one.
    ``title``: drawn in the report style (with ``note``, e.g. "mean ± sd over 3 seeds", on a
    line of its own); in the paper style the note is the legend's title.  ``ax``: draw the
    curves (not ``panels``) into it, with the legend on it.
    """
    style = style or REPORT
    colors = sweep_colors(list(values) if values is not None else list(series))
    head = "\n".join(t for t in (title, note) if t) if style.titles else None
    legend_title = None if style.titles else note
    if panels:
        return _panels_figure(series, ylabel, head, colors, spread or {}, panels, style=style,
                              legend_title=legend_title)
    own = ax is None
    if own:
        fig = Figure(figsize=(style.width_in * 0.75, 3.2 * style.width_in / 7 + 1.0
                              if style.narrow else 3.2), layout="constrained")
        ax = fig.add_subplot()
    fig = ax.figure
    for (label, ys), color in zip(series.items(), colors, strict=True):
        _curve(ax, ys, (spread or {}).get(label), color, (styles or {}).get(label, "-"),
               str(label))
    _axes_style(ax, ylabel)
    if head:
        ax.set_title(head)
    if not series:
        return fig
    small = "x-small" if len(series) > 8 else None
    if not own:
        ax.legend(fontsize="x-small", title=legend_title)
    elif style.narrow:  # below the axes, in columns
        ncol = min(3, len(series))
        rows = -(-len(series) // ncol)
        fig.set_size_inches(style.width_in, 2.3 + 0.17 * style.font_pt / 9 * (rows + 1))
        fig.legend(loc="outside lower center", ncol=ncol, fontsize=small, title=legend_title)
    else:  # beside the axes, in columns of up to 12, never over the curves and bands
        ncol = 1 + (len(series) - 1) // 12
        fig.set_size_inches(style.width_in, 3.2)
        fig.legend(loc="outside right upper", ncol=ncol, fontsize=small, title=legend_title)
    return fig


def _panels_figure(series: dict, ylabel: str, title: str | None, colors: list, spread: dict,
                   panels: dict[str, tuple[str, str]], *, style: FigureStyle,
                   legend_title: str | None) -> Figure:
    """``sweep_figure`` with ``panels``: up to 3 panels a row (2 in a narrow figure), shared
    axes, one legend."""
    order = list(dict.fromkeys(panels[label][0] for label in series))
    ncols = min(2 if style.narrow else 3, len(order))
    nrows = math.ceil(len(order) / ncols)
    width = style.width_in
    fig = Figure(figsize=(width, 0.7 + 2.4 * nrows * min(1.0, width / 7) + 0.6 * style.narrow),
                 layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False, sharex=True, sharey=True)
    for (label, ys), color in zip(series.items(), colors, strict=True):
        head, curve = panels[label]
        _curve(axes.flat[order.index(head)], ys, spread.get(label), color, "-", curve)
    for n, ax in enumerate(axes.flat):
        if n >= len(order):
            ax.set_axis_off()
            continue
        ax.set_title(order[n], fontsize=style.font_pt - 1)
        _axes_style(ax, ylabel if n % ncols == 0 else None)
        if n + ncols < len(order):  # a panel below it: the step is labelled there
            ax.set_xlabel("")
        else:  # the lowest of its column, above an empty slot or not
            ax.xaxis.set_tick_params(labelbottom=True)
    if title:
        fig.suptitle(title)
    handles, labels = axes.flat[0].get_legend_handles_labels()
    if style.narrow:
        fig.legend(handles, labels, loc="outside lower center", ncol=min(3, len(labels)),
                   title=legend_title)
    else:
        fig.legend(handles, labels, loc="outside right upper", title=legend_title)
    return fig


def plot_sweep(out_png: str | Path, series: dict[str, list[float]], ylabel: str,
               title: str | None, *, formats=("png",), style: FigureStyle | None = None,
               **curves) -> list[Path]:
    """``sweep_figure`` written as ``out_png`` (and the extra formats beside it); the paths."""
    style = style or REPORT
    with style_context(style):
        return save(sweep_figure(series, ylabel, title, style=style, **curves), out_png,
                    formats)
