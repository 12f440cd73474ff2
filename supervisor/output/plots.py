"""Paper-style figures of a run, drawn with matplotlib's Agg canvas (no display needed).

`write_plots` draws, into RUN_DIR/plots/ (PNG at 200 dpi, plus PDF / SVG beside it on request;
styles, limits and formats in ``figure_style``; in the report style each titled with the
scenario and its parameters, ``figure_titles.run_title``, and what it shows):
- `final_layout.png`: the last step as in the paper's figures (Tardós et al. 2018, Figs. 5-14):
  agents as small red circles, MST links as gray lines, coverage regions W_i and sensing disks
  B(p_i, s) in blue, covered targets as small gray circles and targets no agent covers (none
  within s, ``common.metrics.targets_covered``) as orange crosses, the fictitious rectangle Q(k)
  in green (or the fixed area for method `static`), and for method `importance` the importance
  function φ(q) = Σ_j exp(−|q − o_j|² / (2σ²)) as gray levels (darker = higher);
- `trajectories.png`: every agent's path, one colour, line style and marker each (``AGENT_DASHES``,
  ``AGENT_MARKERS``: two agents on one path, as agents 1 and 4 of the base scenario along
  y = 0, stay apart: the solid paths are drawn first, the dashed and dotted ones over them), and
  every target's (dashed gray); hollow marker at the start, filled at the end (orange cross:
  uncovered at the last step);
- `metrics.png`: coverage, Σ_i |p_i − O| and H against the step; `diagnostics.png`: one panel
  per metric present among `PLOT_METRICS` (``figure_series``).
Both maps have equal axes limited to the data plus a small margin.  The figure functions draw
in the report style unless given another (``write_plots``: the paper style).  Figures are built with
`matplotlib.figure.Figure`, never pyplot: no global state, no backend.  Every figure function
draws into a new figure, or into the ``ax`` it is given (its legend then on that axes).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Polygon, Rectangle
from matplotlib.patheffects import Normal, Stroke

from covtrack.supervisor.output.figure_series import (
    COUNT_METRICS,
    PLOT_METRICS,
    plot_diagnostics,
    plot_metrics,
    plot_sweep,
)
from covtrack.supervisor.output.figure_style import (
    AGENT_RED,
    CELL_BLUE,
    DISK_BLUE,
    RECT_GREEN,
    REPORT,
    TARGET_GRAY,
    TREE_GRAY,
    UNCOVERED_GID,
    UNCOVERED_ORANGE,
    FigureStyle,
    add_legend,
    box_corners,
    covered_mask,
    map_figure,
    save,
    style_context,
    tight_limits,
)
from covtrack.supervisor.output.figure_titles import run_title

__all__ = ["AGENT_DASHES", "AGENT_MARKERS", "COUNT_METRICS", "PLOT_METRICS", "draw_layout",
           "finish_map", "layout_figure", "layout_points", "legend_handles", "map_axes",
           "place_legend", "plot_diagnostics", "plot_layout", "plot_metrics", "plot_sweep",
           "plot_trajectories", "trajectories_figure", "trajectory_points", "write_plots"]
AGENT_DASHES = ("-", (0, (5, 2)), (0, (5, 1.5, 1, 1.5)), (0, (1, 1.3)))  # solid first: drawn under
AGENT_MARKERS = ("s", "^", "D", "v", "P", "X", "*")  # along each path; "o": start and end
UNCOVERED_STYLE = {"marker": "X", "ls": "", "color": UNCOVERED_ORANGE, "mec": "k", "mew": 0.4,
                   "ms": 7, "gid": UNCOVERED_GID}


def _xy(items: list[dict], key: str = "pos") -> np.ndarray:
    return np.asarray([it[key] for it in items], dtype=np.float64).reshape(-1, 2)


def layout_points(record: dict, params: dict) -> np.ndarray:
    """What the layout must show: every agent's disk, every target, Q(k) and the area."""
    s = float(params["sensing_radius_m"])
    pos = _xy(record["agents"])
    return np.vstack([pos - s, pos + s, _xy(record["targets"]),
                      box_corners(record.get("rect")), box_corners(params.get("area"))])


def _draw_importance(ax, record: dict, params: dict, lims: tuple) -> None:
    """φ over the view as gray levels, the paper's concentric importance circles."""
    targets = _xy(record["targets"])
    if params.get("method") != "importance" or not len(targets):
        return
    two_sigma2 = 2.0 * float(params.get("density_sigma2", 0.5))
    gx, gy = np.meshgrid(np.linspace(lims[0], lims[1], 300), np.linspace(lims[2], lims[3], 300))
    d2 = (gx[..., None] - targets[:, 0]) ** 2 + (gy[..., None] - targets[:, 1]) ** 2
    phi = np.exp(-d2 / two_sigma2).sum(axis=-1)
    levels = np.linspace(0.05, max(phi.max(), 0.1), 8)
    ax.contourf(gx, gy, phi, levels=levels, cmap="Greys", vmin=0.0, vmax=1.6 * levels[-1],
                alpha=0.6, zorder=0)  # at most a mid gray: the targets and tree stay visible


def _draw_agents(ax, record: dict, s: float, halo: bool = False) -> None:
    """Coverage regions, sensing disks, tree links, agents and centroids; ``halo``: the links
    edged in white (over the gray levels of φ)."""
    effects = [Stroke(linewidth=2.8, foreground="white"), Normal()] if halo else None
    agents = record["agents"]
    for a in agents:
        if len(a.get("cell") or []) >= 3:
            ax.add_patch(Polygon(a["cell"], closed=True, fc=CELL_BLUE, alpha=0.12, zorder=1))
            ax.add_patch(
                Polygon(a["cell"], closed=True, fill=False, ec=CELL_BLUE, lw=1.0, zorder=2)
            )
        ax.add_patch(Circle(a["pos"], s, fill=False, ec=DISK_BLUE, lw=0.7, ls=":", zorder=2))
    where = {a["id"]: a["pos"] for a in agents}
    for i, j in record.get("mst_edges", []):
        if i in where and j in where:
            (x0, y0), (x1, y1) = where[i], where[j]
            ax.plot([x0, x1], [y0, y1], color=TREE_GRAY, lw=1.4, zorder=3, path_effects=effects)
    pos, cen = _xy(agents), _xy(agents, "centroid")
    ax.plot(cen[:, 0], cen[:, 1], "x", color=CELL_BLUE, ms=4, zorder=4)
    ax.plot(pos[:, 0], pos[:, 1], "o", color=AGENT_RED, mec="k", mew=0.5, ms=5, zorder=5)


def _draw_box(ax, box: list | None, style: str) -> None:
    if box is not None:
        xmin, xmax, ymin, ymax = (float(v) for v in box)
        ax.add_patch(Rectangle((xmin, ymin), xmax - xmin, ymax - ymin, fill=False,
                               ec=RECT_GREEN, lw=1.3, ls=style, zorder=3))


def _draw_frame(ax, record: dict, params: dict) -> None:
    """The fictitious rectangle Q(k) (green), else the fixed area (green, dashed)."""
    if record.get("rect") is not None:
        _draw_box(ax, record["rect"], "-")
    else:
        _draw_box(ax, params.get("area"), "--")


def _draw_targets(ax, record: dict, params: dict) -> int:
    """Covered targets as gray dots, uncovered ones as orange crosses; the number uncovered."""
    tg = _xy(record["targets"])
    covered = np.asarray(covered_mask(record, params), dtype=bool)
    ax.plot(tg[covered, 0], tg[covered, 1], "o", color=TARGET_GRAY, mec="white", mew=0.6, ms=4.5,
            zorder=4)  # the white edge: seen on φ's gray levels too
    if (~covered).any():
        ax.plot(tg[~covered, 0], tg[~covered, 1], zorder=6, **UNCOVERED_STYLE)
    return int((~covered).sum())


def _uncovered_handle(n: int, total: int) -> Line2D:
    style = {k: v for k, v in UNCOVERED_STYLE.items() if k != "gid"}
    return Line2D([], [], label=f"uncovered targets ({n} of {total})", **style)


def legend_handles(record: dict, params: dict, uncovered: int) -> list[Line2D]:
    s = float(params["sensing_radius_m"])
    handles = [
        Line2D([], [], marker="o", ls="", color=AGENT_RED, mec="k", label="agents"),
        Line2D([], [], color=CELL_BLUE, label="coverage regions"),
        Line2D([], [], color=DISK_BLUE, ls=":", label=f"sensing disks (s = {s:g} m)"),
        Line2D([], [], color=TREE_GRAY, lw=1.4, label="MST links"),
        Line2D([], [], marker="x", ls="", color=CELL_BLUE, ms=4, label="centroids"),
    ]
    if record["targets"]:
        dot = Line2D([], [], marker="o", ls="", color=TARGET_GRAY, ms=4, label="targets")
        handles.insert(1, dot)
    if uncovered:
        handles.insert(2, _uncovered_handle(uncovered, len(record["targets"])))
    if record.get("rect") is not None:
        handles.append(Line2D([], [], color=RECT_GREEN, label="fictitious rectangle"))
    elif params.get("area") is not None:
        handles.append(Line2D([], [], color=RECT_GREEN, ls="--", label="area"))
    return handles


def finish_map(ax, lims: tuple, what: str | None, fig: Figure | None = None,
               run: str | None = None) -> None:
    """Limits, equal axes, labels; ``what`` the figure shows as the axes' title (None: none)
    and the run's title (``figure_titles.run_title``) above the whole figure, so that a long one
    is not held to the axes' width (it ran into a legend on the right)."""
    ax.set_xlim(lims[0], lims[1])
    ax.set_ylim(lims[2], lims[3])
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    if what:
        ax.set_title(what)
    if fig is not None and run:
        fig.suptitle(run)


def map_axes(ax, lims: tuple, legend_rows: int, title: str | None, style: FigureStyle,
             legend_cols: int | None = None) -> tuple[Figure, object, bool | None]:
    """(figure, axes, legend below?) for a map: a new figure sized for ``style``, or ``ax``'s
    own figure (legend None: on that axes)."""
    if ax is not None:
        return ax.figure, ax, None
    fig, below = map_figure(lims, legend_rows, len((title or "").splitlines()), style,
                            legend_cols)
    return fig, fig.add_subplot(), below


def place_legend(fig: Figure, ax, handles: list, below: bool | None, style: FigureStyle,
                 ncol: int | None = None) -> None:
    """The figure's legend outside the axes, or (``below`` None: axes given by the caller) a
    legend on those axes."""
    if below is None:
        ax.legend(handles=handles, loc="best", fontsize="x-small")
    else:
        add_legend(fig, handles, below, style, ncol)


def draw_layout(ax, record: dict, params: dict, lims: tuple) -> int:
    """Everything of one step on ``ax`` (φ, cells, disks, tree, Q(k), targets); # uncovered."""
    _draw_importance(ax, record, params, lims)
    _draw_agents(ax, record, float(params["sensing_radius_m"]),
                 halo=params.get("method") == "importance")
    _draw_frame(ax, record, params)
    return _draw_targets(ax, record, params)


def layout_figure(record: dict, params: dict, title: str | None = None, *,
                  style: FigureStyle | None = None, ax=None, lims: tuple | None = None,
                  name: str = "final layout") -> Figure:
    """One step drawn as in the paper's figures; equal axes, tight limits (``lims`` if given).
    ``title``: the run's, above the figure; the report style also names the step above the
    axes (``name, step k``)."""
    style = style or REPORT
    lims = lims or tight_limits(layout_points(record, params))
    fig, ax, below = map_axes(ax, lims, 9, title, style)
    uncovered = draw_layout(ax, record, params, lims)
    what = f"{name}, step {record['step']}" if style.titles else None
    finish_map(ax, lims, what, fig, title)
    place_legend(fig, ax, legend_handles(record, params, uncovered), below, style)
    return fig


def plot_layout(out_png: Path, record: dict, params: dict, *, title: str | None = None,
                formats=("png",), style: FigureStyle | None = None) -> list[Path]:
    """``layout_figure`` written as ``out_png`` (and the extra formats beside it)."""
    style = style or REPORT
    with style_context(style):
        return save(layout_figure(record, params, title, style=style), out_png, formats)


def _paths(records: list[dict], kind: str) -> dict:
    """id -> (n, 2) array of positions over the steps where that id appears."""
    out: dict = {}
    for rec in records:
        for it in rec[kind]:
            out.setdefault(it["id"], []).append(it["pos"])
    return {i: np.asarray(p, dtype=np.float64).reshape(-1, 2) for i, p in sorted(out.items())}


def _draw_target_paths(ax, records: list[dict], params: dict) -> list[Line2D]:
    """Dashed target paths; end markers gray, or orange crosses if uncovered at the last step."""
    last = records[-1]
    uncovered = {t["id"] for t, c in zip(last["targets"], covered_mask(last, params),
                                         strict=True) if not c}
    for p in _paths(records, "targets").values():
        ax.plot(p[:, 0], p[:, 1], "--", color=TARGET_GRAY, lw=0.8)
        ax.plot(*p[0], "s", mfc="none", mec=TARGET_GRAY, ms=3.5)
        ax.plot(*p[-1], "s", color=TARGET_GRAY, ms=3.5)
    if uncovered:
        end = _xy([t for t in last["targets"] if t["id"] in uncovered])
        ax.plot(end[:, 0], end[:, 1], zorder=6, **UNCOVERED_STYLE)
    if not any(r["targets"] for r in records):
        return []
    handles = [Line2D([], [], ls="--", color=TARGET_GRAY, label="targets")]
    if uncovered:
        handles.append(_uncovered_handle(len(uncovered), len(last["targets"])))
    return handles


def agent_style(n: int) -> dict:
    """The n-th agent's colour (tab10, as the Rerun trails), line style and path marker."""
    return {"color": f"C{n % 10}", "ls": AGENT_DASHES[n % len(AGENT_DASHES)],
            "marker": AGENT_MARKERS[n % len(AGENT_MARKERS)]}


def _draw_agent_paths(ax, records: list[dict]) -> list[Line2D]:
    """Agent paths, one colour, line style and marker each (``agent_style``), the solid ones
    drawn first so that a dashed or dotted path over one of them leaves it visible; a marker
    every ~1/6 of the path, offset per agent; labelled if <= 10."""
    paths = _paths(records, "agents")
    handles = []
    order = sorted(enumerate(paths.items()), key=lambda e: e[0] % len(AGENT_DASHES))
    for z, (n, (_, p)) in enumerate(order):
        st = agent_style(n)
        every = max(2, len(p) // 6)
        lw = 2.4 if st["ls"] == "-" else 1.1  # a solid path under another shows on both sides
        start = 1 + (n * every // max(1, len(paths))) % (every - 1)  # not on the start marker
        ax.plot(p[:, 0], p[:, 1], color=st["color"], ls=st["ls"], lw=lw, marker=st["marker"],
                ms=3.4, mec="white", mew=0.3, markevery=(start, every), zorder=2 + 0.01 * z)
        ax.plot(*p[0], "o", mfc="white", mec=st["color"], mew=1.2, ms=5, zorder=3)
        ax.plot(*p[-1], "o", color=st["color"], mec="k", mew=0.5, ms=5, zorder=3)
    for n, i in enumerate(paths):
        st = agent_style(n)
        if len(paths) <= 10:
            handles.append(Line2D([], [], color=st["color"], ls=st["ls"],
                                  lw=2.0 if st["ls"] == "-" else 1.1, marker=st["marker"],
                                  ms=3.4, mec="white", mew=0.3, label=f"agent {i}"))
    if len(paths) > 10:
        handles.append(Line2D([], [], color="C0", lw=1.3, label=f"agents ({len(paths)})"))
    return handles


def trajectory_points(records: list[dict], params: dict) -> np.ndarray:
    """Every position drawn on the trajectories figure, and the area's corners if drawn."""
    pts = [_xy(rec[kind]) for rec in records for kind in ("agents", "targets")]
    return np.vstack([*pts, box_corners(params.get("area"))])


def trajectories_figure(records: list[dict], params: dict, title: str | None = None, *,
                        style: FigureStyle | None = None, ax=None) -> Figure:
    """Agent paths and target paths (dashed gray); hollow start, filled end markers."""
    style = style or REPORT
    lims = tight_limits(trajectory_points(records, params))
    n_agents = len({a["id"] for rec in records for a in rec["agents"]})
    cols = 3 if style.narrow else 4  # short labels
    fig, ax, below = map_axes(ax, lims, min(n_agents, 10) + 4, title, style, cols)
    handles = _draw_target_paths(ax, records, params) + _draw_agent_paths(ax, records)
    handles += [Line2D([], [], marker="o", mfc="none", mec="k", ls="", label="start"),
                Line2D([], [], marker="o", color="k", ls="", label="end")]
    _draw_box(ax, params.get("area"), "--")
    what = (f"trajectories, steps {records[0]['step']}-{records[-1]['step']}" if style.titles
            else None)
    finish_map(ax, lims, what, fig, title)
    place_legend(fig, ax, handles, below, style, cols)
    return fig


def plot_trajectories(out_png: Path, records: list[dict], params: dict, *,
                      title: str | None = None, formats=("png",),
                      style: FigureStyle | None = None) -> list[Path]:
    """``trajectories_figure`` written as ``out_png`` (and the extra formats beside it)."""
    style = style or REPORT
    with style_context(style):
        return save(trajectories_figure(records, params, title, style=style), out_png, formats)


def write_plots(run_dir: Path, records: list[dict], metrics_rows: list[dict], params: dict, *,
                formats=("png",), title: str | None = None,
                style: FigureStyle | None = None) -> list[Path]:
    """Write plots/final_layout.png, trajectories.png, metrics.png and diagnostics.png (and the
    other ``formats`` beside each) in ``style`` (default: the paper style, as ``covtrack
    plot``).

    ``params`` is summary.json's ``params`` block; ``title`` defaults to ``run_title`` of the
    run directory in the report style, none in the paper style.  Returns the paths written,
    figure by figure, PNG first.
    """
    if not records:
        raise ValueError(f"no steps to plot for {run_dir}")
    style = style or FigureStyle()
    plots = Path(run_dir) / "plots"
    if title is None and style.titles:
        title = run_title(Path(run_dir), params)
    kw = {"title": title, "formats": formats, "style": style}
    return [
        *plot_layout(plots / "final_layout.png", records[-1], params, **kw),
        *plot_trajectories(plots / "trajectories.png", records, params, **kw),
        *plot_metrics(plots / "metrics.png", metrics_rows, params, **kw),
        *plot_diagnostics(plots / "diagnostics.png", metrics_rows, params, **kw),
    ]
