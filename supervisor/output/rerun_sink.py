"""Rerun sink: logs each completed step of a run, and the run's events, to a Rerun recording.

The supervisor hands every step record (the `steps.jsonl` object of docs/outputs.md) and its
metrics row to `RerunSink.log_step`, and events (warnings, faults) to `RerunSink.log_event`.
Everything is logged on the sequence timeline `step`. Colours, radii and labels are logged once
per entity as static data; only geometry changes per step.

Entity paths (all 2D, world coordinates in metres, `world` flipped so y is up), the blueprint
and the metric groups are listed in docs/outputs.md, "`recording.rrd`".

One entity per agent and per target, so each can be selected, hidden and inspected on its own;
the three archetypes of an agent share its entity (itself and `lloyd`: two rows per step).
Rows go out in columns a few steps at a time (`rerun_columns.ColumnBuffer`: the same rows,
~4x less CPU per step). An agent or target absent from a step's record is emptied at that step
(empty batches, not `rr.Clear`, which keeps the static style), so the viewer does not keep
drawing it at its last position.

Two aggregates stay, on purpose: `world/tree` (the MST is a property of the team, not of one
agent) and the trails: the blueprint gives `world/trails` and `world/target_trails` a visible
time range from −∞ to the time cursor, so the viewer draws the whole path so far (Rerun's
documented way to draw trails) while the file grows linearly. Visible time ranges are set per
entity path in the blueprint, which is written before the first step, so the trail paths must be
known in advance; one aggregate also costs one `log` call per step instead of one per agent.

Modes: `file` (default; a file sink at `path`), `serve` (a gRPC server on 0.0.0.0:9876, Rerun's
default, so reachable from the network; its URL in `.url`), `spawn` (start a local viewer),
`connect` (to a viewer at `connect_url`), `off` (a no-op object). Each sink owns its own
`rr.RecordingStream`, so one process can write several recordings in turn.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from covtrack.supervisor.output.rerun_columns import ColumnBuffer
from covtrack.supervisor.output.rerun_layout import (
    CENTERS,
    DARK_GREEN,
    GRAY,
    GREEN,
    HALF_SIZES,
    POSITIONS,
    TREE_GRAY,
    Y_UP,
    agent_style,
    as_float,
    cell_strip,
    event_level,
    file_batcher,
    knowledge_entities,
    knowledge_styles,
    make_blueprint,
    metric_path,
    run_warnings,
    scalar,
    target_style,
    trail_colors,
    vec2s,
    xy,
)

MODES = ("file", "serve", "spawn", "connect", "off")
# every recording not closed whole: referenced until closed, never collected otherwise (see
# RerunSink.close; a command exits without the interpreter's teardown, covtrack.entry)
_LIVE: list = []
_NONE = np.zeros((0, 2))


class RerunSink:
    """Logs step records, metrics rows and events to one Rerun recording (module docstring)."""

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
        flush_s: float | None = None,  # rows wait this long at most (default: 10 s in a file)
    ) -> None:
        if mode not in MODES:
            raise ValueError(f"RerunSink mode {mode!r} is not one of {MODES}")
        if mode == "file" and path is None:
            raise ValueError("RerunSink mode 'file' needs a path (e.g. RUN_DIR/recording.rrd)")
        self.mode = mode
        self.path = Path(path) if mode == "file" else None
        self.url: str | None = connect_url if mode == "connect" else None
        self._s = float(params["sensing_radius_m"])
        self._importance = params.get("method") == "importance"
        self._area = params.get("area")
        (self._half,) = vec2s((self._s, self._s), HALF_SIZES)  # every sensing disk's half size
        sigma = math.sqrt(float(params.get("density_sigma2", 0.5)))  # σ, 2σ, 3σ rings
        (self._rings,) = vec2s(np.repeat([1.0, 2.0, 3.0], 2) * sigma, HALF_SIZES)
        self._shown: dict[str, set] = {"agents": set(), "targets": set()}  # drawn last step
        self._styled: dict[str, set] = {"agents": set(), "targets": set(), "knowledge": set()}
        self._prev: dict[str, tuple] = {}  # kind -> (ids, positions) of the previous step
        self._series: set[str] = set()
        self._rect_shown, self._step = False, 0
        self._rec: rr.RecordingStream | None = None
        self._buf = ColumnBuffer((10.0 if mode == "file" else 0.1) if flush_s is None else flush_s)
        if mode == "off":
            return
        if batcher_config is None and mode == "file":
            batcher_config = file_batcher()
        self._rec = rr.RecordingStream(
            app_id, recording_id=recording_id, batcher_config=batcher_config
        )
        _LIVE.append(self._rec)
        # every recording is closed here (close); rerun-sdk's own exit handler would flush
        # them all again, and blocks forever on one whose file writer died (a full disk)
        rr.unregister_shutdown()
        self._open(make_blueprint())
        self._log_static(run_warnings(params))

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

    def _log_static(self, warnings: list[str]) -> None:
        """The y-up transform, the aggregates' styles, the fixed area and the run's warnings
        (`events/run`, at step 0), once."""
        thin, thick = rr.Radius.ui_points(1.0), rr.Radius.ui_points(2.0)
        styles = {
            "world": Y_UP,
            "world/tree": rr.LineStrips2D.from_fields(colors=[TREE_GRAY], radii=[thick]),
            "world/trails": rr.LineStrips2D.from_fields(radii=[thick]),
            "world/target_trails": rr.LineStrips2D.from_fields(colors=[GRAY], radii=[thin]),
            "world/rect": rr.Boxes2D.from_fields(colors=[GREEN], radii=[thick]),
        }
        if self._area is not None:
            x0, x1, y0, y1 = (float(v) for v in self._area)
            styles["world/area"] = rr.Boxes2D(mins=[x0, y0], sizes=[x1 - x0, y1 - y0],
                                              colors=[DARK_GREEN], radii=[thick])
        for path, arch in styles.items():
            self._rec.log(path, arch, static=True)
        for text in warnings:
            self.log_event(0, "WARN", text, kind="run")

    def _style(self, kind: str, i: object) -> None:
        """Static colours, radii and the label of agent or target `i`, the first time it shows."""
        if kind == "agents":
            agent, lloyd = agent_style(i, self._s)
            self._rec.log(f"world/agents/{i}", *agent, static=True)
            self._rec.log(f"world/agents/{i}/lloyd", *lloyd, static=True)
        else:
            style = target_style(i, self._s, self._importance)
            self._rec.log(f"world/targets/{i}", *style, static=True)
        self._styled[kind].add(i)

    def log_step(self, record: dict, metrics: Mapping[str, object]) -> None:
        """Log one step record (steps.jsonl schema) and its metrics row at time `step`."""
        if self._rec is None:
            return
        self._step = int(record["step"])
        agents = sorted(record["agents"], key=lambda a: a["id"])
        targets = sorted(record.get("targets", []), key=lambda t: t["id"])
        self._log_agents(agents)
        self._log_tree(agents, record.get("mst_edges", []))
        self._log_targets(targets)
        self._log_rect(record.get("rect"))
        for path, arch in knowledge_entities(record):  # network information model
            if path not in self._styled["knowledge"]:
                self._rec.log(path, knowledge_styles()[path], static=True)
                self._styled["knowledge"].add(path)
            self._at(path, arch)
        self._log_metrics(metrics)
        if self._buf.due():
            self._buf.flush(self._rec)

    def _at(self, path: str, *items) -> None:
        self._buf.put(path, self._step, items)  # at the current step, through the buffer

    def log_event(self, step: int, level: str, text: str, *, kind: str = "supervisor") -> None:
        """Log one text event at time `step` on the `step` timeline, entity `events/<kind>`.

        Contract: `step` is the step the event belongs to (an int >= 0; for a fault during a
        step, that step's number, logged or not); `level` one of TRACE, DEBUG, INFO, WARN,
        ERROR, CRITICAL (any case; WARNING means WARN); `text` one line for a
        person, e.g. "agent:3 lost, respawned (attempt 2)"; `kind` a path segment naming the
        source ([A-Za-z0-9_-], e.g. "faults"; "run" is the sink's own warnings). A negative step,
        an unknown level or a bad kind raise ValueError (nothing is logged). The event is a
        `rr.TextLog(text, level=level)`; several events may share a step, and steps may come
        in any order. A no-op in mode `off` and after `close()`. The `step` time is set on the
        calling thread only (Rerun's time context is per thread); `log_step`'s rows carry their
        own step, so events and steps may interleave freely.
        """
        if self._rec is None:
            return
        if int(step) < 0 or not kind.replace("_", "").replace("-", "").isalnum():
            raise ValueError(f"log_event: bad step {step!r} or kind {kind!r}")
        self._rec.set_time("step", sequence=int(step))
        self._rec.log(f"events/{kind}", rr.TextLog(str(text), level=event_level(level)))

    def _log_agents(self, agents: list[dict]) -> None:
        log, ids = self._at, tuple(a["id"] for a in agents)
        pos = xy(agents, "pos")
        for a, p in zip(agents, pos, strict=True):
            if a["id"] not in self._styled["agents"]:
                self._style("agents", a["id"])
            here = [*vec2s(p, POSITIONS, CENTERS), self._half, cell_strip(a.get("cell"))]
            log(f"world/agents/{a['id']}", here)
            log(f"world/agents/{a['id']}/lloyd", vec2s([a["centroid"], a["goal"]], POSITIONS))
        for gone in self._left("agents", ids):
            log(f"world/agents/{gone}", vec2s(_NONE, POSITIONS, CENTERS, HALF_SIZES),
                cell_strip(None))
            log(f"world/agents/{gone}/lloyd", vec2s(_NONE, POSITIONS))
        self._log_trail("agents", ids, pos, "world/trails")

    def _left(self, kind: str, ids: tuple) -> list:
        """Ids drawn at the previous step and absent now (to be emptied), sorted."""
        gone = sorted(self._shown[kind] - set(ids), key=str)
        self._shown[kind] = set(ids)
        return gone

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
        self._at(path, strips, *extra)

    def _log_tree(self, agents: list[dict], edges: list) -> None:
        where = {a["id"]: a["pos"] for a in agents}
        links = [[where[i], where[j]] for i, j in edges if i in where and j in where]
        strips = np.asarray(links, dtype=np.float64).reshape(-1, 2, 2)
        self._at("world/tree", rr.LineStrips2D.from_fields(strips=strips))

    def _log_targets(self, targets: list[dict]) -> None:
        log, ids = self._at, tuple(t["id"] for t in targets)
        pos = xy(targets, "pos")
        for t, p in zip(targets, pos, strict=True):
            if t["id"] not in self._styled["targets"]:
                self._style("targets", t["id"])
            rings = [*vec2s(np.tile(p, (3, 1)), CENTERS), self._rings] if self._importance else []
            log(f"world/targets/{t['id']}", [*vec2s(p, POSITIONS), *rings])
        for gone in self._left("targets", ids):
            empty = (POSITIONS, CENTERS, HALF_SIZES) if self._importance else (POSITIONS,)
            log(f"world/targets/{gone}", vec2s(_NONE, *empty))
        self._log_trail("targets", ids, pos, "world/target_trails")

    def _log_rect(self, rect: list | None) -> None:
        if rect is None:
            if self._rect_shown:
                self._at("world/rect", rr.Boxes2D.from_fields(centers=_NONE, half_sizes=_NONE))
                self._rect_shown = False
            return
        xmin, xmax, ymin, ymax = (float(v) for v in rect)
        self._at("world/rect", rr.Boxes2D.from_fields(
            centers=[(xmin + xmax) / 2, (ymin + ymax) / 2],
            half_sizes=[(xmax - xmin) / 2, (ymax - ymin) / 2]))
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
            self._at(path, scalar(x))

    def close(self) -> None:
        """Flush everything and disconnect the sink (the file is complete afterwards)."""
        if self._rec is None:
            return
        rec, self._rec = self._rec, None
        try:  # a file is flushed whole; a viewer that went away is not waited for forever
            self._buf.flush(rec)
            rec.flush() if self.mode == "file" else rec.flush(timeout_sec=10.0)
            rec.disconnect()
        except BaseException:
            # kept referenced for good: rerun-sdk's RecordingStream.__del__ sweeps its orphaned
            # recordings, and one whose file writer died (a full disk) blocks that sweep forever
            with contextlib.suppress(Exception):
                rec.disconnect()
            raise
        _LIVE.remove(rec)

    def __enter__(self) -> RerunSink:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
