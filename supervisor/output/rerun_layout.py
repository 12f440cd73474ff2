"""What the Rerun recording looks like: colours, metric groups, the blueprint, array helpers.

The entity paths are described in ``supervisor.output.rerun_sink``; this module holds what the
viewer is told about them (the default blueprint) and the pure helpers of the sink.

The blueprint (``make_blueprint``):

- the time panel is pinned to the sequence timeline ``step`` (``rrb.TimePanel(timeline=...)``),
  collapsed, playing 10 steps/s; without it the viewer may open on ``log_time`` and show nothing;
- a 2D view ``world (y up)`` with origin ``/`` and contents ``/world/**``: the origin is the root so
  that the static ``Transform3D(scale=[1, -1, 1])`` logged on ``world`` (``Y_UP``) is applied.
  Rerun's 2D camera always maps +y to screen-down (rerun-io/rerun#1387, view coordinates are
  ignored in 2D); flipping y between ``/`` and ``/world`` shows the scene y-up as in ``plots/``.
  The logged data stay the true world coordinates (selection panel, dataframes); labels are
  drawn upright (they are placed at the transformed point, not mirrored); the cursor readout of
  the view is in the root frame, i.e. with y negated. Points, lines, ellipses and boxes are
  drawn without face culling, so the mirror hides nothing (only meshes are culled). The trail
  entities get a visible time range from −∞ to the cursor, so their per-step segments add up to
  the whole path;
- under it a text-log view of ``/events``;
- beside them one time-series view per metric group (``METRIC_GROUPS``), so that no plot mixes
  series whose scales differ by orders of magnitude (cost vs metres vs counts vs messages).
"""

from __future__ import annotations

import math
import re
from functools import lru_cache

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from covtrack.supervisor.output.rerun_columns import Scalar, Strip, Vec2s

TRAIL_PATHS = ("world/trails", "world/target_trails")
Y_UP = rr.Transform3D(scale=[1.0, -1.0, 1.0])
"""Logged statically on ``world``: mirrors y so that Rerun's y-down 2D view shows +y up."""

METRIC_GROUPS: dict[str, tuple[str, tuple[str, ...]]] = {
    "cost": ("cost H (Eq. 13)", ("cost_H",)),
    "distances": (
        "distances (m)",
        ("sum_dist_to_center", "mean_dist_to_center", "mst_length", "min_agent_spacing",
         "divergence_m"),
    ),
    "counts": ("counts", ("targets_covered", "boundary_agents", "connected")),
    "messages": ("messages per step", ()),  # msgs_<kind> of the protocol, rects_*
    "transport": (
        "transport per step",
        ("msgs_acks", "msgs_retransmitted", "msgs_lost", "msgs_stale", "msgs_rejected"),
    ),
    "delivery": ("best-effort delivery", ("max_tree_link_ratio", "tree_components",
                                          "beacons_missing", "beacons_stale")),
    "timing": ("step wall time (ms)", ("step_wall_ms",)),
    "other": ("other metrics", ()),
}
"""group -> (plot title, columns). Columns not listed go by prefix: ``msgs_``/``rects_`` to
``messages``, a ``_ms`` suffix to ``timing``, everything else to ``other``."""

_GROUP_OF = {col: g for g, (_, cols) in METRIC_GROUPS.items() for col in cols}
EVENT_LEVELS = ("TRACE", "DEBUG", "INFO", "WARN", "ERROR", "CRITICAL")


def file_batcher() -> rr.ChunkBatcherConfig:
    """File mode batches up to 2 s of steps per chunk: files 4-7x smaller than one chunk per
    step (benchmarks/bench_rerun.py). steps.jsonl, not the recording, is what must survive a
    crash; close() flushes."""
    return rr.ChunkBatcherConfig(flush_tick=2.0, flush_num_bytes=8 << 20)


RED, GRAY, BLUE, ORANGE = (220, 30, 30), (110, 110, 110), (30, 80, 220), (240, 140, 0)
LIGHT_BLUE, TREE_GRAY = (120, 160, 255), (150, 150, 150)
GREEN, DARK_GREEN = (0, 170, 0), (0, 110, 0)
RING_GRAYS = ((90, 90, 90), (140, 140, 140), (190, 190, 190))
"""Importance rings σ, 2σ, 3σ: darker inside, as the paper's gray levels."""
TAB10 = "1f77b4 ff7f0e 2ca02c d62728 9467bd 8c564b e377c2 7f7f7f bcbd22 17becf"
PALETTE = tuple(tuple(int(h[k : k + 2], 16) for k in (0, 2, 4)) for h in TAB10.split())
"""matplotlib's tab10, so the trails match plots/trajectories.png."""


def xy(items: list[dict], key: str) -> np.ndarray:
    return np.asarray([it[key] for it in items], dtype=np.float64).reshape(-1, 2)


POSITIONS = rr.Points2D.descriptor_positions()
STRIPS = rr.LineStrips2D.descriptor_strips()
CENTERS = rr.Ellipses2D.descriptor_centers()
HALF_SIZES = rr.Ellipses2D.descriptor_half_sizes()
SCALARS = rr.Scalars.descriptor_scalars()


def vec2s(points: object, *descriptors: rr.ComponentDescriptor) -> list:
    """Vec2D components (positions, centers, half sizes), one flat float32 array shared by
    every descriptor given, made an Arrow array only when sent (``rerun_columns``)."""
    flat = np.asarray(points, dtype=np.float32).reshape(-1)
    return [Vec2s(flat, d) for d in descriptors]


def scalar(x: float) -> Scalar:
    """One ``Scalars`` value (as ``vec2s``)."""
    return Scalar(x, SCALARS)


def cell_strip(cell: list | None) -> Strip:
    """Coverage region W_i as one closed line strip; no strip if it has < 3 vertices."""
    ring = np.asarray(cell if cell and len(cell) >= 3 else [], dtype=np.float32).reshape(-1, 2)
    if len(ring):
        ring = np.concatenate([ring, ring[:1]])
    return Strip(ring, STRIPS)


@lru_cache(maxsize=64)
def trail_colors(slots: tuple[int, ...]) -> rr.LineStrips2D:
    """Per-segment trail colours (agent slot n gets PALETTE[n]), converted once per layout."""
    return rr.LineStrips2D.from_fields(colors=[PALETTE[n % len(PALETTE)] for n in slots])


def agent_style(i: object, s: float) -> tuple[list, list]:
    """Static styles of ``world/agents/<i>`` and of its ``lloyd`` child (s = sensing radius)."""
    thin, thick = rr.Radius.ui_points(1.0), rr.Radius.ui_points(2.0)
    return [
        rr.Points2D.from_fields(labels=[f"a{i}"], colors=[RED], radii=[0.06 * s]),
        rr.LineStrips2D.from_fields(colors=[BLUE], radii=[thick]),
        rr.Ellipses2D.from_fields(colors=[LIGHT_BLUE], line_radii=[thin]),
    ], [rr.Points2D.from_fields(colors=[BLUE, ORANGE], radii=[0.025 * s, 0.02 * s])]


def target_style(t: object, s: float, importance: bool) -> list:
    """Static styles of ``world/targets/<t>`` (label hidden in the view, shown on hover)."""
    point = rr.Points2D.from_fields(
        labels=[f"t{t}"], colors=[GRAY], radii=[0.04 * s], show_labels=False
    )
    rings = rr.Ellipses2D.from_fields(
        colors=list(RING_GRAYS), line_radii=[rr.Radius.ui_points(1.0)]
    )
    return [point, rings] if importance else [point]


def as_float(value: object) -> float | None:
    """A finite float from a metric value (number, bool, numeric string), else None."""
    if isinstance(value, bool):
        return float(value)
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def metric_group(name: str) -> str:
    if name in _GROUP_OF:
        return _GROUP_OF[name]
    if name.startswith(("msgs_", "rects_")):
        return "messages"
    return "timing" if name.endswith("_ms") else "other"


def metric_path(name: str) -> str:
    """``metrics/<group>/<column>`` (characters outside [A-Za-z0-9_.-] become ``_``)."""
    return f"metrics/{metric_group(name)}/" + re.sub(r"[^A-Za-z0-9_.-]", "_", name)


def event_level(level: str) -> str:
    """A Rerun text-log level from ``level`` (case-insensitive; ``WARNING`` means ``WARN``)."""
    norm = str(level).upper()
    norm = "WARN" if norm == "WARNING" else norm
    if norm not in EVENT_LEVELS:
        raise ValueError(f"event level {level!r} is not one of {EVENT_LEVELS} (or WARNING)")
    return norm


def run_warnings(params: dict) -> list[str]:
    """The warnings of a run known from its ``params`` block (as in summary.json)."""
    if not params.get("sensing_reduced"):
        return []
    return [f"sensing radius reduced to r/2 = {params['sensing_radius_m']} m (r < 2s)"]


def make_blueprint() -> rrb.Blueprint:
    """World view (y up) over the event log, beside one plot per metric group; time = step."""
    history = rrb.VisibleTimeRanges(
        timeline="step",
        start=rrb.TimeRangeBoundary.infinite(),
        end=rrb.TimeRangeBoundary.cursor_relative(),
    )
    world = rrb.Spatial2DView(
        origin="/",
        contents=["+ /world/**"],
        name="world (y up)",
        overrides={f"/{p}": history for p in TRAIL_PATHS},
    )
    events = rrb.TextLogView(origin="/events", name="events")
    plots = [
        rrb.TimeSeriesView(origin=f"/metrics/{group}", name=title)
        for group, (title, _) in METRIC_GROUPS.items()
    ]
    layout = rrb.Horizontal(
        rrb.Vertical(world, events, row_shares=[5, 1]),
        rrb.Grid(*plots),
        column_shares=[3, 2],
    )
    time = rrb.TimePanel(timeline="step", state="collapsed", fps=10.0)
    return rrb.Blueprint(layout, time, collapse_panels=True)


KNOWLEDGE_PATHS = ("world/heard", "world/unknown_targets", "world/known_by")
"""Network information model: the radio links agent -> target heard this step (thin, light
blue), the targets no agent's tree knew (large red rings), and on each known target a label
naming the agents whose tree knew it (``t3: a0-a5``; two trees, two lists)."""


def knowledge_styles() -> dict[str, object]:
    """The static styles of ``KNOWLEDGE_PATHS``."""
    return {"world/heard": rr.LineStrips2D.from_fields(colors=[LIGHT_BLUE],
                                                       radii=[rr.Radius.ui_points(0.75)]),
            "world/unknown_targets": rr.Points2D.from_fields(colors=[RED],
                                                             radii=[rr.Radius.ui_points(7.0)]),
            "world/known_by": rr.Points2D.from_fields(colors=[LIGHT_BLUE],
                                                      radii=[rr.Radius.ui_points(2.0)])}


def id_ranges(ids) -> str:
    """``[0, 1, 2, 5]`` -> ``"a0-a2, a5"``."""
    out, ids = [], sorted(ids)
    for n, i in enumerate(ids):
        if n and i == ids[n - 1] + 1:
            out[-1][1] = i
        else:
            out.append([i, i])
    return ", ".join(f"a{a}" if a == b else f"a{a}-a{b}" for a, b in out)


def knowledge_entities(record: dict) -> list[tuple[str, object]]:
    """(path, archetype) of one step's knowledge, empty in the service model."""
    agents = record["agents"]
    if not any("known_targets" in a for a in agents):
        return []
    where = {t["id"]: t["pos"] for t in record.get("targets", [])}
    links = [[a["pos"], where[t]] for a in agents for t in a.get("heard_targets", ())
             if t in where]
    by = {t: [a["id"] for a in agents if t in a.get("known_targets", ())] for t in sorted(where)}
    unknown = [where[t] for t in by if not by[t]]
    known = [t for t in by if by[t]]
    return [("world/heard", rr.LineStrips2D.from_fields(
                strips=np.asarray(links, dtype=np.float64).reshape(-1, 2, 2))),
            ("world/unknown_targets", rr.Points2D.from_fields(
                positions=np.asarray(unknown, dtype=np.float64).reshape(-1, 2))),
            ("world/known_by", rr.Points2D.from_fields(
                positions=np.asarray([where[t] for t in known], dtype=np.float64).reshape(-1, 2),
                labels=[f"t{t}: {id_ranges(by[t])}" for t in known]))]
