"""What the Rerun recording looks like: colours, the blueprint, and array helpers of the sink.

The entity paths and the views are described in ``supervisor.output.rerun_sink``.
"""

from __future__ import annotations

import math
import re
from functools import lru_cache
from itertools import chain

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

KEY_METRICS = (
    "cost_H",
    "sum_dist_to_center",
    "mean_dist_to_center",
    "targets_covered",
    "mst_length",
    "min_agent_spacing",
)
TRAIL_PATHS = ("world/trails", "world/target_trails")



def file_batcher() -> rr.ChunkBatcherConfig:
    """File mode batches up to 2 s of steps per chunk: files 4-7x smaller than one chunk per
    step (benchmarks/bench_rerun.py). steps.jsonl, not the recording, is what must survive a
    crash; close() flushes."""
    return rr.ChunkBatcherConfig(flush_tick=2.0, flush_num_bytes=8 << 20)


RED, GRAY, BLUE, ORANGE = (220, 30, 30), (110, 110, 110), (30, 80, 220), (240, 140, 0)
LIGHT_BLUE, TREE_GRAY = (120, 160, 255), (150, 150, 150)
GREEN, DARK_GREEN = (0, 170, 0), (0, 110, 0)
TAB10 = "1f77b4 ff7f0e 2ca02c d62728 9467bd 8c564b e377c2 7f7f7f bcbd22 17becf"
PALETTE = tuple(tuple(int(h[k : k + 2], 16) for k in (0, 2, 4)) for h in TAB10.split())
"""matplotlib's tab10, so the trails match plots/trajectories.png."""


def xy(items: list[dict], key: str) -> np.ndarray:
    return np.asarray([it[key] for it in items], dtype=np.float64).reshape(-1, 2)


def closed_cells(agents: list[dict]) -> np.ndarray:
    """Cells as one (n, m, 2) array of closed strips, padded by repeating the first vertex.

    Equal-length strips take Rerun's numpy fast path, and one `np.fromiter` over every
    coordinate is ~6x faster than an array per cell (0.18 vs 1.06 ms, 16 cells of 64 vertices)."""
    cells = [c for c in (a.get("cell") or [] for a in agents) if len(c) >= 3]
    if not cells:
        return np.zeros((0, 2, 2))
    lens = np.fromiter(map(len, cells), dtype=np.intp, count=len(cells))
    flat = np.fromiter(chain.from_iterable(chain.from_iterable(cells)), dtype=np.float64)
    starts = np.cumsum(lens) - lens
    j = np.arange(lens.max() + 1)
    return flat.reshape(-1, 2)[starts[:, None] + np.where(j < lens[:, None], j, 0)]


@lru_cache(maxsize=64)
def trail_colors(slots: tuple[int, ...]) -> rr.LineStrips2D:
    """Per-segment trail colours (agent slot n gets PALETTE[n]), converted once per layout."""
    return rr.LineStrips2D.from_fields(colors=[PALETTE[n % len(PALETTE)] for n in slots])


@lru_cache(maxsize=16)
def ring_colors(n_targets: int) -> rr.Ellipses2D:
    """Importance rings σ, 2σ, 3σ: darker inside, as the paper's gray levels."""
    shades = [(g, g, g) for g in np.repeat([90, 140, 190], n_targets)]
    return rr.Ellipses2D.from_fields(colors=shades, line_radii=[rr.Radius.ui_points(1.0)])


def as_float(value: object) -> float | None:
    """A finite float from a metric value (number, bool, numeric string), else None."""
    if isinstance(value, bool):
        return float(value)
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def metric_path(name: str) -> str:
    return "metrics/" + re.sub(r"[^A-Za-z0-9_.-]", "_", name)


def make_blueprint() -> rrb.Blueprint:
    """The 2D world view beside one plot per key metric and one for the others."""
    history = rrb.VisibleTimeRanges(
        timeline="step",
        start=rrb.TimeRangeBoundary.infinite(),
        end=rrb.TimeRangeBoundary.cursor_relative(),
    )
    world = rrb.Spatial2DView(
        origin="/world", name="world", overrides={f"/{p}": history for p in TRAIL_PATHS}
    )
    plots = [rrb.TimeSeriesView(origin=f"/metrics/{m}", name=m) for m in KEY_METRICS]
    others = rrb.TimeSeriesView(
        origin="/metrics",
        contents=["+ $origin/**"] + [f"- /metrics/{m}" for m in KEY_METRICS],
        name="other metrics",
    )
    layout = rrb.Horizontal(world, rrb.Grid(*plots, others), column_shares=[3, 2])
    return rrb.Blueprint(layout, collapse_panels=True)
