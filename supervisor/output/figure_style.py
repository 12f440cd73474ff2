"""What every figure of ``plots.py`` shares: the styles, formats, limits, legends, coverage.

- Styles (``FigureStyle``, made by ``figure_style``): ``"paper"`` (the default) is one column of a
  two-column page, 3.5 in wide, 8 pt text, no titles: a paper's caption says what a figure
  shows; ``"report"`` is a whole page, 7 in wide, 9 pt text, with the run's title above the
  figure and what it shows above the axes.  Width and font size can be set in both.  PNG at
  200 dpi, PDF / SVG as vectors with TrueType fonts (``pdf.fonttype = 42``); the rcParams are
  applied with ``style_context(style)`` (a scoped rc_context), around building and saving.
- Formats: PNG is always written (other tools read ``plots/*.png``); ``pdf`` and ``svg`` are
  written beside it, same stem.
- Limits: the data's bounding box plus ``MARGIN`` of its larger side on every side, equal aspect
  (the axes box, not the limits, adapts: ``adjustable="box"``).
- Coverage: target j is covered when within s of some agent, decided by
  ``covtrack.common.metrics.targets_covered`` on a one-target view, so the marks agree with the
  ``targets_covered`` column of metrics.csv by construction.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import matplotlib
import numpy as np
from matplotlib.figure import Figure

from covtrack.common.metrics import View, targets_covered

FORMATS = ("png", "pdf", "svg")
DPI = 200  # [dots per inch] PNG: 1400 px wide, sharp on screen and in print; PDF, SVG: vector
WIDTH_IN = 7.0  # [in] the report style's width: a whole page
PAPER_WIDTH_IN = 3.5  # [in] the paper style's: one column of a two-column page
STYLES = ("paper", "report")
FONT_PT = {"paper": 8.0, "report": 9.0}
WIDTH_RANGE_IN = (1.5, 20.0)
FONT_RANGE_PT = (4.0, 24.0)
NARROW_IN = 5.0  # below this width a map's legend goes below it, not beside it
MARGIN = 0.04
PAPER_RC = {
    "font.size": 9,
    "axes.titlesize": 9,
    "figure.titlesize": 10,
    "axes.labelsize": 9,
    "xtick.labelsize": 8,
    "ytick.labelsize": 8,
    "legend.fontsize": 8,
    "legend.frameon": False,
    "pdf.fonttype": 42,
    "svg.fonttype": "none",
    "savefig.dpi": DPI,
}
AGENT_RED, TARGET_GRAY, TREE_GRAY = "#d71e1e", "#6e6e6e", "#969696"
CELL_BLUE, DISK_BLUE, RECT_GREEN = "#1e50dc", "#5a8cff", "#00aa00"
UNCOVERED_ORANGE = "#ff8c00"
UNCOVERED_GID = "uncovered_targets"


def parse_formats(formats: str | Iterable[str] | None) -> tuple[str, ...]:
    """``"png,pdf"`` / ``["svg"]`` -> ``("png", "pdf")`` / ``("png", "svg")``: PNG always first.

    An unknown format is a ValueError naming it and the known ones.
    """
    if formats is None:
        items: list[str] = []
    elif isinstance(formats, str):
        items = [f.strip().lower() for f in formats.split(",") if f.strip()]
    else:
        items = [str(f).strip().lower() for f in formats]
    bad = [f for f in items if f not in FORMATS]
    if bad:
        raise ValueError(f"--format: unknown format {bad[0]!r} (expected some of "
                         f"{', '.join(FORMATS)}, comma-separated)")
    return tuple(f for f in FORMATS if f == "png" or f in items)


@dataclass(frozen=True)
class FigureStyle:
    """How a figure looks: ``name`` ("paper" or "report"), its width and its font size."""

    name: str = "paper"
    width_in: float = PAPER_WIDTH_IN
    font_pt: float = FONT_PT["paper"]

    @property
    def titles(self) -> bool:
        """Whether figures carry titles (the report style) or leave them to a caption."""
        return self.name == "report"

    @property
    def narrow(self) -> bool:
        """Too narrow for a legend beside a map: it goes below, in two columns."""
        return self.width_in < NARROW_IN

    def rc(self) -> dict:
        f = self.font_pt
        return {**PAPER_RC, "font.size": f, "axes.titlesize": f, "figure.titlesize": f + 1,
                "axes.labelsize": f, "xtick.labelsize": f - 1, "ytick.labelsize": f - 1,
                "legend.fontsize": f - 1}


REPORT = FigureStyle("report", WIDTH_IN, FONT_PT["report"])


def _number(name: str, value, bounds: tuple[float, float], unit: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        v = math.nan
    if not (math.isfinite(v) and bounds[0] <= v <= bounds[1]):
        raise ValueError(f"{name}: must be a number of {unit} in [{bounds[0]:g}, "
                         f"{bounds[1]:g}], got {value!r}")
    return v


def figure_style(style: str | FigureStyle = "paper", width: float | None = None,
                 font_size: float | None = None) -> FigureStyle:
    """The ``FigureStyle`` named ``style`` ("paper", "report"), with ``width`` [in] and
    ``font_size`` [pt] if given; a bad value is a ValueError naming the parameter."""
    if isinstance(style, FigureStyle):
        base = style
    elif style in STYLES:
        base = FigureStyle() if style == "paper" else REPORT
    else:
        raise ValueError(f"style: expected one of {', '.join(STYLES)}, got {style!r}")
    return FigureStyle(
        base.name,
        base.width_in if width is None else _number("width", width, WIDTH_RANGE_IN, "inches"),
        base.font_pt if font_size is None else _number("font_size", font_size, FONT_RANGE_PT,
                                                       "points"))


@contextmanager
def style_context(style: FigureStyle):
    """The rcParams of ``style`` for the figures built and saved inside the block."""
    with matplotlib.rc_context(style.rc()):
        yield


@contextmanager
def paper_style():
    """The rcParams of ``PAPER_RC`` (the report style's sizes) inside the block."""
    with matplotlib.rc_context(PAPER_RC):
        yield


def save(fig: Figure, out_png: str | Path, formats: Iterable[str] = ("png",)) -> list[Path]:
    """Write ``fig`` as ``out_png`` and, per extra format, beside it; the paths, PNG first."""
    out = Path(out_png)
    out.parent.mkdir(parents=True, exist_ok=True)
    written = []
    for fmt in parse_formats(formats):
        path = out.with_suffix(f".{fmt}")
        fig.savefig(path, format=fmt, dpi=DPI, bbox_inches="tight", pad_inches=0.03)
        written.append(path)
    return written


def tight_limits(points: np.ndarray, margin: float = MARGIN) -> tuple[float, float, float, float]:
    """(xmin, xmax, ymin, ymax): the points' bounding box grown by ``margin`` × its larger side."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    (xmin, ymin), (xmax, ymax) = pts.min(axis=0), pts.max(axis=0)
    pad = margin * max(xmax - xmin, ymax - ymin, 1e-3)
    return xmin - pad, xmax + pad, ymin - pad, ymax + pad


def box_corners(box) -> np.ndarray:
    """The two corners of an (xmin, xmax, ymin, ymax) box as points (none for None)."""
    if box is None:
        return np.empty((0, 2))
    return np.asarray([[box[0], box[2]], [box[1], box[3]]], dtype=np.float64)


def map_figure(lims: tuple[float, float, float, float], legend_rows: int,
               title_lines: int = 0, style: FigureStyle = REPORT,
               legend_cols: int | None = None) -> tuple[Figure, bool]:
    """A figure for an equal-aspect x-y map of ``lims``; True if the legend goes below it.

    Wide views (height < 0.6 width) and narrow figures (``style.narrow``) put the legend below
    in columns, the others on the right; the height follows the view's aspect (2.4 in, or half
    of a narrower width, to 7.5 in) so little of the page is left blank, plus room for a figure
    title of ``title_lines`` lines (else the axes, held to their aspect, leave it none and it
    touches the axes' title).
    """
    width = style.width_in
    dx, dy = lims[1] - lims[0], lims[3] - lims[2]
    below = dy < 0.6 * dx or style.narrow
    axes_w = width - (0.7 if below else 2.2)
    if style.narrow:  # the legend's rows, each ~1.6 times the font size
        rows = -(-legend_rows // (legend_cols or legend_columns(style)))
        extra = 0.6 + 0.1 * title_lines + 0.16 * style.font_pt / 9 * (rows + 1)
    else:
        extra = 1.0 + 0.1 * title_lines + (0.18 * (legend_rows // 4 + 1) if below else 0.0)
    height = float(np.clip(axes_w * dy / max(dx, 1e-9) + extra, min(2.4, 0.5 * width), 7.5))
    return Figure(figsize=(width, height), layout="constrained"), below


def legend_columns(style: FigureStyle) -> int:
    return 2 if style.narrow else 4


def add_legend(fig: Figure, handles: list, below: bool, style: FigureStyle = REPORT,
               ncol: int | None = None) -> None:
    """The legend outside the axes: below in ``ncol`` columns (default: up to 4, 2 in a narrow
    figure), or on the right in one (centred on the height, clear of a figure title at the
    top)."""
    if below:
        fig.legend(handles=handles, loc="outside lower center",
                   ncol=min(ncol or legend_columns(style), len(handles)))
    else:
        fig.legend(handles=handles, loc="outside right center")


def covered_mask(record: dict, params: dict) -> list[bool]:
    """Per target of ``record``: within s of some agent (``common.metrics.targets_covered``)."""
    pos = {a["id"]: tuple(a["pos"]) for a in record["agents"]}
    s = float(params["sensing_radius_m"])
    r = float(params.get("comm_radius_m", 2 * s))
    method = str(params.get("method", "boundaries"))
    sigma2 = float(params.get("density_sigma2", 0.5))
    return [
        targets_covered(View(pos, [tuple(t["pos"])], None, s, r, method, sigma2)) == 1.0
        for t in record["targets"]
    ]


def sweep_colors(values: list) -> list:
    """One colour per sweep case: ordered (numeric) values get a sequential colormap (viridis,
    dark = smallest, by rank so uneven spacing stays readable); other values tab10 colours."""
    numeric = all(isinstance(v, int | float) and not isinstance(v, bool) for v in values)
    if not numeric or len(values) < 2:
        return [f"C{n % 10}" for n in range(len(values))]
    cmap = matplotlib.colormaps["viridis"]
    rank = {v: n for n, v in enumerate(sorted(set(values)))}
    top = max(1, len(rank) - 1)
    return [cmap(0.05 + 0.8 * rank[v] / top) for v in values]
