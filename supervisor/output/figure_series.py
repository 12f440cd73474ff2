"""Figures of values against the step: a run's metrics panels and a sweep's curves.

- ``plot_metrics``: one panel per metric of ``PLOT_METRICS`` present in the rows, its quantity
  and unit as the y-label (``common.metrics``: H = Σ_i ∫_{V_i∩Q} min(|q−p_i|², s²) φ(q) dq is a
  squared distance integrated over an area, m²·m² = m⁴ with φ unit-free (φ = 1, or the importance
  function Σ_j exp(−|q−o_j|²/(2σ²))); distances in m; counts unit-free with integer ticks); the
  targets-covered panel spans 0 to the number of targets, with that number drawn dashed; the
  ``connected`` panel (the true r-disk graph of the true positions, the paper's guarantee) is a
  no / yes step line.
- ``plot_sweep``: one curve per parameter value (the parametric studies, Tardós et al. 2018,
  Figs. 9-14), with an optional band per curve (mean ± sd over a sweep's replicates).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from covtrack.supervisor.output.figure_style import (
    TARGET_GRAY,
    WIDTH_IN,
    paper_style,
    save,
    sweep_colors,
)

PLOT_METRICS = {
    "cost_H": "cost H [m⁴]",
    "sum_dist_to_center": "Σ distances to O [m]",  # short: a panel is under 2 in high
    "mean_dist_to_center": "mean distance to O [m]",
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


def _panel(ax, m: str, x: np.ndarray, y: np.ndarray, n_targets: int | None) -> None:
    ax.plot(x, y, "-", color="C0", lw=1.3)
    ax.set_ylabel(PLOT_METRICS[m])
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


def metrics_figure(rows: list[dict], params: dict | None = None,
                   title: str | None = None) -> Figure:
    """The metrics panels (2 columns), the step on x of the bottom panel of each column."""
    series = {m: _series(rows, m) for m in PLOT_METRICS}
    present = [m for m, (x, _) in series.items() if len(x)]
    ncols = 2 if len(present) > 1 else 1
    nrows = max(1, math.ceil(len(present) / ncols))
    fig = Figure(figsize=(WIDTH_IN, 0.5 + 1.95 * nrows), layout="constrained")  # room for a label
    axes = fig.subplots(nrows, ncols, squeeze=False)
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
                 title: str | None = None, formats=("png",)) -> list[Path]:
    """``metrics_figure`` written as ``out_png`` (and the extra formats beside it)."""
    with paper_style():
        return save(metrics_figure(rows, params, title), out_png, formats)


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


def sweep_figure(series: dict[str, list[float]], ylabel: str, title: str, *,
                 values: list | None = None, spread: dict[str, list[float]] | None = None,
                 styles: dict[str, str] | None = None,
                 panels: dict[str, tuple[str, str]] | None = None) -> Figure:
    """One curve per parameter value (key = legend label), the step on x.

    ``values``: the swept values, one per series in order; numbers get a sequential colormap
    (``figure_style.sweep_colors``), else (or without them) tab10 colours.  ``spread``: per
    label, a standard deviation per step, drawn as a band of ± that around the curve (NaN: no
    band there).  ``styles``: per label, a matplotlib line style (a grid's second key).
    ``panels``: per label, (panel title, curve label): a grid drawn as one panel per value of
    its other keys (``styles`` unused), so that the bands of 18 curves do not pile up in one.
    """
    colors = sweep_colors(list(values) if values is not None else list(series))
    if panels:
        return _panels_figure(series, ylabel, title, colors, spread or {}, panels)
    fig = Figure(figsize=(WIDTH_IN * 0.75, 3.2), layout="constrained")
    ax = fig.add_subplot()
    for (label, ys), color in zip(series.items(), colors, strict=True):
        _curve(ax, ys, (spread or {}).get(label), color, (styles or {}).get(label, "-"),
               str(label))
    _axes_style(ax, ylabel)
    ax.set_title(title)
    if series:  # beside the axes, in columns of up to 12, never over the curves and bands
        ncol = 1 + (len(series) - 1) // 12
        fig.set_size_inches(WIDTH_IN * 0.75 + 1.6 * ncol, 3.2)
        fig.legend(loc="outside right upper", ncol=ncol,
                   fontsize="x-small" if len(series) > 8 else None)
    return fig


def _panels_figure(series: dict, ylabel: str, title: str, colors: list, spread: dict,
                   panels: dict[str, tuple[str, str]]) -> Figure:
    """``sweep_figure`` with ``panels``: up to 3 panels a row, shared axes, one legend."""
    order = list(dict.fromkeys(panels[label][0] for label in series))
    ncols = min(3, len(order))
    nrows = math.ceil(len(order) / ncols)
    fig = Figure(figsize=(WIDTH_IN + 1.4, 0.7 + 2.4 * nrows), layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False, sharex=True, sharey=True)
    for (label, ys), color in zip(series.items(), colors, strict=True):
        head, curve = panels[label]
        _curve(axes.flat[order.index(head)], ys, spread.get(label), color, "-", curve)
    for n, ax in enumerate(axes.flat):
        if n >= len(order):
            ax.set_axis_off()
            continue
        ax.set_title(order[n], fontsize=8)
        _axes_style(ax, ylabel if n % ncols == 0 else None)
    fig.suptitle(title)
    handles, labels = axes.flat[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside right upper")
    return fig


def plot_sweep(out_png: str | Path, series: dict[str, list[float]], ylabel: str, title: str,
               *, formats=("png",), **curves) -> Path:
    """``sweep_figure`` written as ``out_png`` (and the extra formats beside it); its path."""
    with paper_style():
        return save(sweep_figure(series, ylabel, title, **curves), out_png, formats)[0]
