"""Rerun sink: logs each completed step of a run to a Rerun recording.

The supervisor hands every step record (the `steps.jsonl` object of docs/outputs.md) and its
metrics row to `RerunSink.log_step`. Everything is logged on the sequence timeline `step`.
Colours, radii and labels are logged once as static data; only geometry changes per step.

Entity paths (all 2D, world coordinates in metres):

| path                  | archetype    | what                                                     |
| --------------------- | ------------ | -------------------------------------------------------- |
| `world/agents`        | Points2D     | agents p_i(k), red, labelled `a<id>` (static labels,     |
|                       |              | re-logged if the set of agents changes; static data has  |
|                       |              | no history, so scrubbing back then shows the new labels) |
| `world/targets`       | Points2D     | targets o_j(k), gray, labelled `t<id>`                   |
| `world/cells`         | LineStrips2D | coverage regions W_i, closed polygons, blue              |
| `world/disks`         | Ellipses2D   | sensing disks B(p_i, s), light blue                      |
| `world/tree`          | LineStrips2D | MST links (`mst_edges`), gray                            |
| `world/rect`          | Boxes2D      | fictitious rectangle Q(k), green (emptied when null)     |
| `world/area`          | Boxes2D      | the fixed area `params["area"]`, static, dark green      |
| `world/importance`    | Ellipses2D   | σ, 2σ, 3σ rings of each target's importance function     |
|                       |              | (method `importance` only)                               |
| `world/centroids`     | Points2D     | centroids C_i, blue                                      |
| `world/goals`         | Points2D     | goals p_i(k+1), orange                                   |
| `world/trails`        | LineStrips2D | one segment p_i(k-1) → p_i(k) per agent present at both  |
|                       |              | steps, coloured per agent (matplotlib's tab10)           |
| `world/target_trails` | LineStrips2D | the same for targets                                     |
| `metrics/<name>`      | Scalars      | every finite numeric value of the metrics row (bools as  |
|                       |              | 0/1, numeric strings parsed; the `step` key skipped)     |

Trails: each step logs only its newest segments; the default blueprint gives `world/trails` and
`world/target_trails` a visible time range from −∞ to the time cursor, so the viewer draws the
whole path so far (Rerun's documented way to draw trails) while the file grows linearly.

The blueprint puts the 2D world view beside a grid of time-series plots: one per key metric
(`KEY_METRICS`) and one "other metrics" plot for the rest (message counters, wall time, ...).

Rerun's 2D view draws +y downward (rerun-io/rerun#1387), so the scene appears mirrored
top-to-bottom relative to the matplotlib figures in `plots/`; hovered coordinates are the true
ones.

Modes: `file` (default; a file sink at `path`), `serve` (a gRPC server on 0.0.0.0:9876, Rerun's
default, so reachable from the network; its URL in `.url`), `spawn` (start a local viewer),
`connect` (to a viewer at `connect_url`), `off` (a no-op object). Each sink owns its own
`rr.RecordingStream`, so one process can write several recordings in turn.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from covtrack.supervisor.output.rerun_layout import (
    BLUE,
    DARK_GREEN,
    GRAY,
    GREEN,
    LIGHT_BLUE,
    ORANGE,
    RED,
    TREE_GRAY,
    as_float,
    closed_cells,
    file_batcher,
    make_blueprint,
    metric_path,
    ring_colors,
    trail_colors,
    xy,
)

MODES = ("file", "serve", "spawn", "connect", "off")


class RerunSink:
    """Logs step records and metrics rows to one Rerun recording (see the module docstring)."""

    def __init__(
        self,
        params: dict,
        *,
        mode: str = "file",
        path: str | Path | None = None,
        connect_url: str | None = None,
        app_id: str = "covtrack",
        recording_id: str | None = None,
        batcher_config: rr.ChunkBatcherConfig | None = None,
    ) -> None:
        if mode not in MODES:
            raise ValueError(f"RerunSink mode {mode!r} is not one of {MODES}")
        if mode == "file" and path is None:
            raise ValueError("RerunSink mode 'file' needs a path (e.g. RUN_DIR/recording.rrd)")
        self.mode = mode
        self.path = Path(path) if mode == "file" else None
        self.url: str | None = connect_url if mode == "connect" else None
        self._s = float(params["sensing_radius_m"])
        self._method = params.get("method")
        self._sigma = math.sqrt(float(params.get("density_sigma2", 0.5)))
        self._area = params.get("area")
        self._agent_ids: tuple | None = None
        self._target_ids: tuple | None = None
        self._prev: dict[str, tuple] = {}  # kind -> (ids, positions) of the previous step
        self._series: set[str] = set()
        self._rect_shown = False
        self._rec: rr.RecordingStream | None = None
        if mode == "off":
            return
        if batcher_config is None and mode == "file":
            batcher_config = file_batcher()
        self._rec = rr.RecordingStream(
            app_id, recording_id=recording_id, batcher_config=batcher_config
        )
        self._open(make_blueprint())
        self._log_static()

    def _open(self, bp: rrb.Blueprint) -> None:
        rec = self._rec
        if self.mode == "file":
            self.path.parent.mkdir(parents=True, exist_ok=True)
            rec.save(self.path, default_blueprint=bp)
        elif self.mode == "serve":
            self.url = rec.serve_grpc(default_blueprint=bp)
        elif self.mode == "spawn":
            rec.spawn(default_blueprint=bp)
        else:
            rec.connect_grpc(self.url, default_blueprint=bp)

    def _log_static(self) -> None:
        """Styles and the fixed area, once: per step only geometry is logged."""
        s, thin, thick = self._s, rr.Radius.ui_points(1.0), rr.Radius.ui_points(2.0)
        styles = {
            "world/agents": rr.Points2D.from_fields(colors=[RED], radii=[0.06 * s]),
            "world/targets": rr.Points2D.from_fields(
                colors=[GRAY], radii=[0.04 * s], show_labels=False
            ),
            "world/centroids": rr.Points2D.from_fields(colors=[BLUE], radii=[0.025 * s]),
            "world/goals": rr.Points2D.from_fields(colors=[ORANGE], radii=[0.02 * s]),
            "world/cells": rr.LineStrips2D.from_fields(colors=[BLUE], radii=[thick]),
            "world/tree": rr.LineStrips2D.from_fields(colors=[TREE_GRAY], radii=[thick]),
            "world/trails": rr.LineStrips2D.from_fields(radii=[thick]),
            "world/target_trails": rr.LineStrips2D.from_fields(colors=[GRAY], radii=[thin]),
            "world/disks": rr.Ellipses2D.from_fields(colors=[LIGHT_BLUE], line_radii=[thin]),
            "world/rect": rr.Boxes2D.from_fields(colors=[GREEN], radii=[thick]),
        }
        if self._area is not None:
            x0, x1, y0, y1 = (float(v) for v in self._area)
            styles["world/area"] = rr.Boxes2D(
                mins=[x0, y0], sizes=[x1 - x0, y1 - y0], colors=[DARK_GREEN], radii=[thick]
            )
        for path, arch in styles.items():
            self._rec.log(path, arch, static=True)

    def log_step(self, record: dict, metrics: Mapping[str, object]) -> None:
        """Log one step record (steps.jsonl schema) and its metrics row at time `step`."""
        if self._rec is None:
            return
        self._rec.set_time("step", sequence=int(record["step"]))
        agents = sorted(record["agents"], key=lambda a: a["id"])
        targets = sorted(record.get("targets", []), key=lambda t: t["id"])
        self._log_agents(agents)
        self._log_tree(agents, record.get("mst_edges", []))
        self._log_targets(targets)
        self._log_rect(record.get("rect"))
        self._log_metrics(metrics)

    def _log_agents(self, agents: list[dict]) -> None:
        log, ids = self._rec.log, tuple(a["id"] for a in agents)
        pos = xy(agents, "pos")
        if ids != self._agent_ids:
            log("world/agents", rr.Points2D.from_fields(labels=[f"a{i}" for i in ids]), static=True)
            self._agent_ids = ids
        log("world/agents", rr.Points2D.from_fields(positions=pos))
        log("world/centroids", rr.Points2D.from_fields(positions=xy(agents, "centroid")))
        log("world/goals", rr.Points2D.from_fields(positions=xy(agents, "goal")))
        half = np.full_like(pos, self._s)
        log("world/disks", rr.Ellipses2D.from_fields(centers=pos, half_sizes=half))
        log("world/cells", rr.LineStrips2D.from_fields(strips=closed_cells(agents)))
        self._log_trail("agents", ids, pos, "world/trails")

    def _log_trail(self, kind: str, ids: tuple, pos: np.ndarray, path: str) -> None:
        """Segments from the previous step's positions to these, for ids present in both."""
        last, self._prev[kind] = self._prev.get(kind), (ids, pos)
        if last is None:
            return
        last_ids, last_pos = last
        if ids == last_ids:
            slots, start, end = tuple(range(len(ids))), last_pos, pos
        else:
            where = {i: n for n, i in enumerate(last_ids)}
            slots = tuple(n for n, i in enumerate(ids) if i in where)
            start, end = last_pos[[where[ids[n]] for n in slots]], pos[list(slots)]
        if not slots:
            return
        strips = rr.LineStrips2D.from_fields(strips=np.stack([start, end], axis=1))
        extra = [trail_colors(slots)] if kind == "agents" else []
        self._rec.log(path, strips, *extra)

    def _log_tree(self, agents: list[dict], edges: list) -> None:
        where = {a["id"]: a["pos"] for a in agents}
        links = [[where[i], where[j]] for i, j in edges if i in where and j in where]
        strips = np.asarray(links, dtype=np.float64).reshape(-1, 2, 2)
        self._rec.log("world/tree", rr.LineStrips2D.from_fields(strips=strips))

    def _log_targets(self, targets: list[dict]) -> None:
        log, ids = self._rec.log, tuple(t["id"] for t in targets)
        pos = xy(targets, "pos")
        if ids != self._target_ids:
            log(
                "world/targets", rr.Points2D.from_fields(labels=[f"t{i}" for i in ids]), static=True
            )
            self._target_ids = ids
        log("world/targets", rr.Points2D.from_fields(positions=pos))
        self._log_trail("targets", ids, pos, "world/target_trails")
        if self._method == "importance" and len(pos):
            k = np.repeat([1.0, 2.0, 3.0], len(pos)) * self._sigma
            rings = rr.Ellipses2D.from_fields(
                centers=np.tile(pos, (3, 1)), half_sizes=np.column_stack([k, k])
            )
            log("world/importance", rings, ring_colors(len(pos)))

    def _log_rect(self, rect: list | None) -> None:
        if rect is None:
            if self._rect_shown:
                none = np.zeros((0, 2))  # an empty batch, not rr.Clear: keeps the static style
                self._rec.log("world/rect", rr.Boxes2D.from_fields(centers=none, half_sizes=none))
                self._rect_shown = False
            return
        xmin, xmax, ymin, ymax = (float(v) for v in rect)
        self._rec.log(
            "world/rect",
            rr.Boxes2D.from_fields(
                centers=[(xmin + xmax) / 2, (ymin + ymax) / 2],
                half_sizes=[(xmax - xmin) / 2, (ymax - ymin) / 2],
            ),
        )
        self._rect_shown = True

    def _log_metrics(self, metrics: Mapping[str, object]) -> None:
        for name, value in metrics.items():
            x = as_float(value)
            if x is None or name == "step":
                continue
            path = metric_path(name)
            if path not in self._series:
                self._rec.log(path, rr.SeriesLines(names=[name]), static=True)
                self._series.add(path)
            self._rec.log(path, rr.Scalars(x))

    def close(self) -> None:
        """Flush everything and disconnect the sink (the file is complete afterwards)."""
        if self._rec is None:
            return
        self._rec.flush()
        self._rec.disconnect()
        self._rec = None

    def __enter__(self) -> RerunSink:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
