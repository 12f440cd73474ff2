"""RerunSink writes the documented entity paths on the `step` timeline; view() without display."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from rerun.chunk import RrdReader

from covtrack.supervisor.output import viewer
from covtrack.supervisor.output.rerun_sink import RerunSink

PARAMS = {"sensing_radius_m": 3.0, "comm_radius_m": 6.0, "method": "boundaries", "area": None}
WORLD = (
    "agents",
    "targets",
    "cells",
    "disks",
    "tree",
    "rect",
    "centroids",
    "goals",
    "trails",
    "target_trails",
)


def synthetic_run(n_steps: int = 5, n_agents: int = 4, n_targets: int = 3) -> list[dict]:
    """Agents on a turning ring with square cells, targets drifting in x, a chain MST."""
    records = []
    for k in range(n_steps):
        agents = []
        for i in range(n_agents):
            a = 2 * math.pi * i / n_agents + 0.1 * k
            x, y = 3 * math.cos(a), 3 * math.sin(a)
            cell = [[x - 1, y - 1], [x + 1, y - 1], [x + 1, y + 1], [x - 1, y + 1]]
            agents.append(
                {
                    "id": i,
                    "pos": [x, y],
                    "centroid": [x + 0.1, y],
                    "goal": [x, y + 0.1],
                    "voronoi": [],
                    "mst": [],
                    "boundary": True,
                    "cell": cell,
                }
            )
        targets = [{"id": j, "pos": [0.3 * k + j, 0.5]} for j in range(n_targets)]
        records.append(
            {
                "step": k,
                "agents": agents,
                "targets": targets,
                "rect": [-4.0, 4.0 + 0.3 * k, -4.0, 4.0],
                "mst_edges": [[i, i + 1] for i in range(n_agents - 1)],
            }
        )
    return records


def metrics_row(k: int) -> dict:
    return {
        "step": k,
        "cost_H": 10.0 - k,
        "targets_covered": 3,
        "connected": True,
        "msgs_ghs_test": 7,
        "note": "not a number",
        "nan_metric": float("nan"),
    }


def write_run(path: Path, records: list[dict], params: dict = PARAMS, **kw) -> None:
    with RerunSink(params, path=path, **kw) as sink:
        for rec in records:
            sink.log_step(rec, metrics_row(rec["step"]))


def temporal_steps(path: Path) -> dict[str, set[int]]:
    """entity path -> the set of `step` values it was logged at (temporal chunks only)."""
    steps: dict[str, set[int]] = {}
    for chunk in RrdReader(path).stream().filter(is_static=False).to_chunks():
        batch = chunk.to_record_batch()
        if "step" in batch.schema.names:
            steps.setdefault(chunk.entity_path, set()).update(batch.column("step").to_pylist())
    return steps


def test_file_mode_logs_every_entity_at_every_step(tmp_path):
    path = tmp_path / "recording.rrd"
    write_run(path, synthetic_run())
    steps = temporal_steps(path)
    for name in WORLD:
        expected = set(range(1, 5)) if "trails" in name else set(range(5))
        assert steps[f"/world/{name}"] == expected, name
    for name in ("cost_H", "targets_covered", "connected", "msgs_ghs_test"):
        assert steps[f"/metrics/{name}"] == set(range(5)), name
    assert "/metrics/note" not in steps and "/metrics/nan_metric" not in steps
    assert "/metrics/step" not in steps
    assert set().union(*steps.values()) == set(range(5))


def test_logged_values_round_trip(tmp_path):
    path = tmp_path / "recording.rrd"
    records = synthetic_run()
    write_run(path, records)
    chunks = RrdReader(path).stream().filter(content="/world/agents", is_static=False)
    batch = chunks.to_chunks()[0].to_record_batch()
    positions = batch.column("Points2D:positions").to_pylist()
    expected = [[a["pos"] for a in rec["agents"]] for rec in records]
    np.testing.assert_allclose(np.asarray(positions), np.asarray(expected), rtol=1e-6)
    cost = RrdReader(path).stream().filter(content="/metrics/cost_H", is_static=False)
    values = cost.to_chunks()[0].to_record_batch().column("Scalars:scalars").to_pylist()
    assert [v[0] for v in values] == [10.0, 9.0, 8.0, 7.0, 6.0]


def test_static_labels_area_and_trail_blueprint(tmp_path):
    path = tmp_path / "recording.rrd"
    params = dict(PARAMS, method="static", area=[-5.0, 5.0, -5.0, 5.0])
    records = synthetic_run(n_steps=3)
    for rec in records:
        rec["rect"] = None
    write_run(path, records, params)
    static = {c.entity_path: c for c in RrdReader(path).stream().filter(is_static=True).to_chunks()}
    assert "/world/area" in static
    labels = [
        c.to_record_batch()
        for c in RrdReader(path)
        .stream()
        .filter(content="/world/agents", is_static=True)
        .to_chunks()
    ]
    found = [b.column(n).to_pylist() for b in labels for n in b.schema.names if "labels" in n]
    assert found == [[["a0", "a1", "a2", "a3"]]]
    assert "/world/rect" not in temporal_steps(path)
    reader = RrdReader(path)
    blueprint = reader.stream(store=reader.blueprints()[0]).to_chunks()
    overrides = {
        c.entity_path.split("/overrides")[-1] for c in blueprint if "/overrides/" in c.entity_path
    }
    assert overrides == {"/world/trails/visualizers", "/world/target_trails/visualizers"}


def test_importance_rings_and_rect_cleared(tmp_path):
    path = tmp_path / "recording.rrd"
    records = synthetic_run(n_steps=4)
    records[2]["rect"] = records[3]["rect"] = None
    write_run(path, records, dict(PARAMS, method="importance"))
    rings = RrdReader(path).stream().filter(content="/world/importance").to_chunks()
    batch = rings[0].to_record_batch()
    assert batch.column("step").to_pylist() == [0, 1, 2, 3]
    assert [len(c) for c in batch.column("Ellipses2D:centers").to_pylist()] == [9] * 4
    rect = RrdReader(path).stream().filter(content="/world/rect", is_static=False).to_chunks()
    rows = {}
    for chunk in rect:
        b = chunk.to_record_batch()
        sizes = b.column("Boxes2D:half_sizes").to_pylist()
        rows.update(zip(b.column("step").to_pylist(), (len(h) for h in sizes), strict=True))
    assert rows == {0: 1, 1: 1, 2: 0}  # emptied once, when Q(k) turned null


def test_trails_follow_agents_that_leave_and_return(tmp_path):
    path = tmp_path / "recording.rrd"
    records = synthetic_run(n_steps=5)
    records[2]["agents"] = [a for a in records[2]["agents"] if a["id"] != 1]
    records[2]["mst_edges"] = [[0, 2], [2, 3]]
    write_run(path, records)
    counts = {}
    for chunk in RrdReader(path).stream().filter(content="/world/trails", is_static=False):
        b = chunk.to_record_batch()
        strips = b.column("LineStrips2D:strips").to_pylist()
        colors = b.column("LineStrips2D:colors").to_pylist()
        for step, st, co in zip(b.column("step").to_pylist(), strips, colors, strict=True):
            assert len(co) == len(st) and all(len(seg) == 2 for seg in st)
            counts[step] = len(st)
    assert counts == {1: 4, 2: 3, 3: 3, 4: 4}  # agent 1 gone at step 2, back from step 3


def test_two_recordings_in_one_process(tmp_path):
    write_run(tmp_path / "a.rrd", synthetic_run(n_steps=2))
    write_run(tmp_path / "b.rrd", synthetic_run(n_steps=4))
    assert set().union(*temporal_steps(tmp_path / "a.rrd").values()) == {0, 1}
    assert set().union(*temporal_steps(tmp_path / "b.rrd").values()) == {0, 1, 2, 3}


def test_off_mode_writes_nothing(tmp_path):
    sink = RerunSink(PARAMS, mode="off", path=tmp_path / "recording.rrd")
    for rec in synthetic_run():
        sink.log_step(rec, metrics_row(rec["step"]))
    sink.close()
    assert list(tmp_path.iterdir()) == []


def test_bad_arguments_are_refused():
    with pytest.raises(ValueError, match="mode"):
        RerunSink(PARAMS, mode="tcp")
    with pytest.raises(ValueError, match="path"):
        RerunSink(PARAMS)


def test_view_without_display_explains_and_fails(tmp_path, capsys):
    assert viewer.view(tmp_path, env={}) == 2
    assert "no Rerun recording" in capsys.readouterr().err
    write_run(tmp_path / "recording.rrd", synthetic_run(n_steps=1))
    assert viewer.view(tmp_path, env={}) == 1
    err = capsys.readouterr().err
    assert "no display" in err and "rerun recording.rrd" in err


def test_view_with_display_launches_the_viewer(tmp_path, monkeypatch):
    write_run(tmp_path / "recording.rrd", synthetic_run(n_steps=1))
    launched = []
    monkeypatch.setattr(viewer.subprocess, "Popen", lambda cmd, **kw: launched.append(cmd))
    assert viewer.view(tmp_path, env={"DISPLAY": ":0"}) == 0
    assert launched[0][-1] == str(tmp_path / "recording.rrd")
    assert "rerun" in " ".join(launched[0][:-1])
