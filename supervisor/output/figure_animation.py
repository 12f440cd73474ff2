"""The layout step by step as an animation: ``covtrack plot RUN_DIR --animate``.

Each frame is one step drawn by ``plots.draw_layout`` (cells, disks, tree, Q(k), targets, φ),
with the step number in the corner, on the same limits for every frame (the union of every
drawn step's view plus a margin) and one legend.  ``RUN_DIR/plots/run.gif`` is written with
matplotlib's ``PillowWriter`` (Pillow comes with matplotlib) at ``FPS`` frames per second;
``run.mp4`` too, with ``FFMpegWriter``, when ``ffmpeg`` is on PATH.

Bounded: at most ``MAX_FRAMES`` frames (``--max-frames``).  A longer run is drawn every
``stride`` steps, stride = ceil(steps / max_frames), and its last step is always the last frame
(``frame_indices``).  The progress is shown on stderr (``progress.Progress``), one frame at a
time.
"""

from __future__ import annotations

import math
import shutil
from contextlib import ExitStack
from pathlib import Path

import numpy as np

from covtrack.supervisor.output.figure_style import (
    FigureStyle,
    add_legend,
    covered_mask,
    map_figure,
    style_context,
    tight_limits,
)
from covtrack.supervisor.output.plots import draw_layout, finish_map, layout_points
from covtrack.supervisor.output.progress import Progress
from covtrack.supervisor.output.sweep_figures import shared_handles

MAX_FRAMES = 200
FPS = 10  # [frames/s], as the Rerun recording plays its steps
DPI = 150  # [dots per inch] 3.5 in: 525 px wide


def frame_indices(n: int, max_frames: int = MAX_FRAMES) -> list[int]:
    """The record indices drawn: every stride-th of ``n``, stride = ceil(n / max_frames), and
    the last one always (so at most ``max_frames`` + 1 when the stride misses it)."""
    if max_frames < 1:
        raise ValueError(f"--max-frames: must be at least 1, got {max_frames}")
    if n <= 0:
        return []
    stride = max(1, math.ceil(n / max_frames))
    picked = list(range(0, n, stride))
    if picked[-1] != n - 1:
        if len(picked) >= max_frames:
            picked[-1] = n - 1  # stays within the cap
        else:
            picked.append(n - 1)
    return picked


def _writers(out_gif: Path):
    """(path, writer) of the GIF, and of the MP4 when ffmpeg is on PATH."""
    from matplotlib.animation import FFMpegWriter, PillowWriter

    out = [(out_gif, PillowWriter(fps=FPS))]
    if shutil.which("ffmpeg"):
        out.append((out_gif.with_suffix(".mp4"), FFMpegWriter(fps=FPS)))
    return out


def animate(run_dir: Path, records: list[dict], params: dict, *,
            style: FigureStyle | None = None, max_frames: int = MAX_FRAMES,
            progress: bool = True) -> list[Path]:
    """Write RUN_DIR/plots/run.gif (and run.mp4 with ffmpeg); the paths written."""
    if not records:
        raise ValueError(f"no steps to animate for {run_dir}")
    style = style or FigureStyle()
    picked = [records[i] for i in frame_indices(len(records), max_frames)]
    out = Path(run_dir) / "plots" / "run.gif"
    out.parent.mkdir(parents=True, exist_ok=True)
    with style_context(style):
        lims = tight_limits(np.vstack([layout_points(r, params) for r in picked]))
        fig, below = map_figure(lims, 9, 0, style)
        ax = fig.add_subplot()
        uncovered = [r for r in picked if not all(covered_mask(r, params))]
        shown = uncovered[0] if uncovered else max(picked, key=lambda r: len(r["targets"]))
        add_legend(fig, shared_handles(shown, params, len(uncovered)), below, style)
        writers = _writers(out)
        bar = Progress(len(picked), "frames", enabled=progress)
        with ExitStack() as stack:
            for path, w in writers:
                stack.enter_context(w.saving(fig, path, dpi=DPI))
            stack.callback(bar.end)
            for rec in picked:
                ax.clear()
                draw_layout(ax, rec, params, lims)
                finish_map(ax, lims, None)
                ax.text(0.01, 0.99, f"step {rec['step']}", transform=ax.transAxes, ha="left",
                        va="top", fontsize=style.font_pt)
                for _, w in writers:
                    w.grab_frame()
                bar.update(1)
    return [path for path, _ in writers]
