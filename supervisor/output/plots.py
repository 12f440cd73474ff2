"""Paper-style figures of a run, drawn with matplotlib's Agg canvas (no display needed).

`write_plots` draws, into RUN_DIR/plots/:
- `final_layout.png`: the last step as in the paper's figures (Tardós et al. 2018, Figs. 5-14):
  agents as small red circles, MST links as gray lines, coverage regions W_i and sensing disks
  B(p_i, s) in blue, targets as small gray circles, the fictitious rectangle Q(k) in green (or
  the fixed area for method `static`), and for method `importance` the importance function
  φ(q) = Σ_j exp(−|q − o_j|² / (2σ²)) as gray levels (darker = higher);
- `trajectories.png`: every agent's path (solid, one colour each) and every target's (dashed),
  hollow marker at the start, filled at the end;
- `metrics.png`: one panel per metric present among `PLOT_METRICS` against the step.

`plot_sweep` draws one curve per parameter value (the parametric studies, Figs. 9-14).
Figures are built with `matplotlib.figure.Figure`, never pyplot: no global state, no backend.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Polygon, Rectangle
from matplotlib.ticker import MaxNLocator

PLOT_METRICS = {
    "cost_H": "cost H",
    "sum_dist_to_center": "sum of distances to O [m]",
    "mean_dist_to_center": "mean distance to O [m]",
    "targets_covered": "targets covered",
    "mst_length": "MST length [m]",
    "min_agent_spacing": "min agent spacing [m]",
}
AGENT_RED, TARGET_GRAY, TREE_GRAY = "#d71e1e", "#6e6e6e", "#969696"
CELL_BLUE, DISK_BLUE, RECT_GREEN = "#1e50dc", "#5a8cff", "#00aa00"
DPI = 120
LEGEND_OUTSIDE = {
    "loc": "upper left",
    "bbox_to_anchor": (1.02, 1.0),
    "fontsize": 8,
    "frameon": False,
}


def _xy(items: list[dict], key: str = "pos") -> np.ndarray:
    return np.asarray([it[key] for it in items], dtype=np.float64).reshape(-1, 2)


def _bounds(record: dict, params: dict) -> tuple[float, float, float, float]:
    """Axis limits holding every agent's disk, every target, Q(k) and the area."""
    s = float(params["sensing_radius_m"])
    pts = [_xy(record["agents"]) + d for d in ((-s, -s), (s, s))] + [_xy(record["targets"])]
    for box in (record.get("rect"), params.get("area")):
        if box is not None:
            pts.append(np.asarray([[box[0], box[2]], [box[1], box[3]]], dtype=np.float64))
    allp = np.vstack(pts)
    (xmin, ymin), (xmax, ymax) = allp.min(axis=0), allp.max(axis=0)
    pad = 0.05 * max(xmax - xmin, ymax - ymin, 1e-9)
    return xmin - pad, xmax + pad, ymin - pad, ymax + pad


def _draw_importance(ax, record: dict, params: dict, lims: tuple) -> None:
    """φ over the view as gray levels, the paper's concentric importance circles."""
    targets = _xy(record["targets"])
    if params.get("method") != "importance" or not len(targets):
        return
    two_sigma2 = 2.0 * float(params.get("density_sigma2", 0.5))
    gx, gy = np.meshgrid(np.linspace(lims[0], lims[1], 300), np.linspace(lims[2], lims[3], 300))
    d2 = (gx[..., None] - targets[:, 0]) ** 2 + (gy[..., None] - targets[:, 1]) ** 2
    phi = np.exp(-d2 / two_sigma2).sum(axis=-1)
    ax.contourf(
        gx,
        gy,
        phi,
        levels=np.linspace(0.05, max(phi.max(), 0.1), 8),
        cmap="Greys",
        alpha=0.6,
        zorder=0,
    )


def _draw_agents(ax, record: dict, s: float) -> None:
    """Coverage regions, sensing disks, tree links, agents and centroids."""
    agents = record["agents"]
    for a in agents:
        if len(a.get("cell") or []) >= 3:
            ax.add_patch(Polygon(a["cell"], closed=True, fc=CELL_BLUE, alpha=0.12, zorder=1))
            ax.add_patch(
                Polygon(a["cell"], closed=True, fill=False, ec=CELL_BLUE, lw=1.2, zorder=2)
            )
        ax.add_patch(Circle(a["pos"], s, fill=False, ec=DISK_BLUE, lw=0.7, ls=":", zorder=2))
    where = {a["id"]: a["pos"] for a in agents}
    for i, j in record.get("mst_edges", []):
        if i in where and j in where:
            (x0, y0), (x1, y1) = where[i], where[j]
            ax.plot([x0, x1], [y0, y1], color=TREE_GRAY, lw=1.6, zorder=3)
    pos, cen = _xy(agents), _xy(agents, "centroid")
    ax.plot(cen[:, 0], cen[:, 1], "x", color=CELL_BLUE, ms=4, zorder=4)
    ax.plot(pos[:, 0], pos[:, 1], "o", color=AGENT_RED, mec="k", mew=0.5, ms=6, zorder=5)


def _draw_box(ax, box: list | None, style: str) -> None:
    if box is not None:
        xmin, xmax, ymin, ymax = (float(v) for v in box)
        ax.add_patch(
            Rectangle(
                (xmin, ymin),
                xmax - xmin,
                ymax - ymin,
                fill=False,
                ec=RECT_GREEN,
                lw=1.5,
                ls=style,
                zorder=3,
            )
        )


def _draw_frame(ax, record: dict, params: dict) -> None:
    """The fictitious rectangle Q(k) (green), else the fixed area (green, dashed)."""
    if record.get("rect") is not None:
        _draw_box(ax, record["rect"], "-")
    else:
        _draw_box(ax, params.get("area"), "--")


def _legend_handles(record: dict, params: dict) -> list[Line2D]:
    s = float(params["sensing_radius_m"])
    handles = [
        Line2D([], [], marker="o", ls="", color=AGENT_RED, mec="k", label="agents"),
        Line2D([], [], color=CELL_BLUE, label="coverage regions"),
        Line2D([], [], color=DISK_BLUE, ls=":", label=f"sensing disks (s = {s:g} m)"),
        Line2D([], [], color=TREE_GRAY, lw=1.6, label="MST links"),
        Line2D([], [], marker="x", ls="", color=CELL_BLUE, ms=4, label="centroids"),
    ]
    if record["targets"]:
        dot = Line2D([], [], marker="o", ls="", color=TARGET_GRAY, ms=4, label="targets")
        handles.insert(1, dot)
    if record.get("rect") is not None:
        handles.append(Line2D([], [], color=RECT_GREEN, label="fictitious rectangle"))
    elif params.get("area") is not None:
        handles.append(Line2D([], [], color=RECT_GREEN, ls="--", label="area"))
    return handles


def plot_layout(out_png: Path, record: dict, params: dict) -> Path:
    """One step drawn as in the paper's figures; equal axes."""
    fig = Figure(figsize=(8, 6), dpi=DPI)
    ax = fig.add_subplot()
    lims = _bounds(record, params)
    _draw_importance(ax, record, params, lims)
    _draw_agents(ax, record, float(params["sensing_radius_m"]))
    _draw_frame(ax, record, params)
    tg = _xy(record["targets"])
    ax.plot(tg[:, 0], tg[:, 1], "o", color=TARGET_GRAY, ms=4, zorder=4)
    ax.set_xlim(lims[0], lims[1])
    ax.set_ylim(lims[2], lims[3])
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"step {record['step']} ({params.get('method', '?')})")
    ax.legend(handles=_legend_handles(record, params), **LEGEND_OUTSIDE)
    return _save(fig, out_png)


def _paths(records: list[dict], kind: str) -> dict:
    """id -> (n, 2) array of positions over the steps where that id appears."""
    out: dict = {}
    for rec in records:
        for it in rec[kind]:
            out.setdefault(it["id"], []).append(it["pos"])
    return {i: np.asarray(p, dtype=np.float64).reshape(-1, 2) for i, p in sorted(out.items())}


def plot_trajectories(out_png: Path, records: list[dict], params: dict) -> Path:
    """Agent paths (solid) and target paths (dashed); hollow start, filled end markers."""
    fig = Figure(figsize=(8, 6), dpi=DPI)
    ax = fig.add_subplot()
    for n, p in enumerate(_paths(records, "targets").values()):
        ax.plot(
            p[:, 0], p[:, 1], "--", color=TARGET_GRAY, lw=0.9, label="targets" if n == 0 else None
        )
        ax.plot(*p[0], "s", mfc="none", mec=TARGET_GRAY, ms=4)
        ax.plot(*p[-1], "s", color=TARGET_GRAY, ms=4)
    for n, (i, p) in enumerate(_paths(records, "agents").items()):
        color = f"C{n % 10}"
        ax.plot(p[:, 0], p[:, 1], "-", color=color, lw=1.4, label=f"agent {i}")
        ax.plot(*p[0], "o", mfc="none", mec=color, ms=6)
        ax.plot(*p[-1], "o", color=color, mec="k", mew=0.5, ms=6)
    ax.plot([], [], "o", mfc="none", mec="k", ls="", label="start")
    ax.plot([], [], "o", color="k", ls="", label="end")
    _draw_box(ax, params.get("area"), "--")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"trajectories, steps {records[0]['step']}-{records[-1]['step']}")
    ax.legend(**LEGEND_OUTSIDE)
    return _save(fig, out_png)


def _series(rows: list[dict], name: str) -> tuple[np.ndarray, np.ndarray]:
    """(steps, values) of one metric; rows may hold numbers or strings (from metrics.csv)."""
    xs, ys = [], []
    for n, row in enumerate(rows):
        try:
            y = float(row[name])
        except (KeyError, TypeError, ValueError):
            continue
        if math.isfinite(y):
            xs.append(float(row.get("step", n)))
            ys.append(y)
    return np.asarray(xs), np.asarray(ys)


def plot_metrics(out_png: Path, rows: list[dict]) -> Path:
    """One panel per metric of PLOT_METRICS present in the rows, against the step."""
    series = {m: _series(rows, m) for m in PLOT_METRICS}
    present = [m for m, (x, _) in series.items() if len(x)]
    ncols = 2 if len(present) > 1 else 1
    nrows = max(1, math.ceil(len(present) / ncols))
    fig = Figure(figsize=(5 * ncols, 2.6 * nrows), dpi=DPI, layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False).ravel()
    for ax, m in zip(axes, present, strict=False):
        x, y = series[m]
        ax.plot(x, y, "-", color="C0", lw=1.5)
        ax.set_title(PLOT_METRICS[m], fontsize=9)
        ax.set_xlabel("step", fontsize=8)
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.grid(alpha=0.3)
    for ax in axes[len(present) :]:
        ax.set_axis_off()
    if not present:
        axes[0].text(0.5, 0.5, "no metrics recorded", ha="center", va="center")
    return _save(fig, out_png)


def write_plots(
    run_dir: Path, records: list[dict], metrics_rows: list[dict], params: dict
) -> list[Path]:
    """Write plots/final_layout.png, plots/trajectories.png and plots/metrics.png."""
    if not records:
        raise ValueError(f"no steps to plot for {run_dir}")
    plots = Path(run_dir) / "plots"
    return [
        plot_layout(plots / "final_layout.png", records[-1], params),
        plot_trajectories(plots / "trajectories.png", records, params),
        plot_metrics(plots / "metrics.png", metrics_rows),
    ]


def plot_sweep(
    out_png: str | Path, series: dict[str, list[float]], ylabel: str, title: str
) -> Path:
    """One curve per parameter value (key = legend label), the step on x."""
    fig = Figure(figsize=(6.5, 4), dpi=DPI, layout="constrained")
    ax = fig.add_subplot()
    for n, (label, ys) in enumerate(series.items()):
        ax.plot(np.arange(len(ys)), ys, "-", color=f"C{n % 10}", lw=1.5, label=str(label))
    ax.set_xlabel("step")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    if series:
        ax.legend(fontsize=8)
    return _save(fig, out_png)


def _save(fig: Figure, out_png: str | Path) -> Path:
    out = Path(out_png)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, format="png", bbox_inches="tight")
    return out
