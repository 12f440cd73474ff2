"""RerunSink writes the documented entities, events and blueprint; view() without display.

Everything is read back from the .rrd with `rerun.chunk.RrdReader` after `close()`; the default
blueprint is the file's separate blueprint store (`RrdReader.blueprints()`)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from rerun.chunk import RrdReader

from covtrack.supervisor.output import viewer
from covtrack.supervisor.output.rerun_layout import METRIC_GROUPS, metric_path
from covtrack.supervisor.output.rerun_sink import RerunSink

PARAMS = {"sensing_radius_m": 3.0, "comm_radius_m": 6.0, "method": "boundaries", "area": None}
AGGREGATES = ("tree", "rect", "trails", "target_trails")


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


def columns(path: Path, entity: str, *, static: bool = False) -> dict[str, list]:
    """Every column of one entity's chunks (static or temporal), concatenated in step order."""
    out: dict[str, list] = {}
    chunks = RrdReader(path).stream().filter(content=entity, is_static=static).to_chunks()
    def first_step(c) -> int:  # a plain int: pyarrow scalars do not compare
        return 0 if static else c.to_record_batch()["step"][0].as_py()

    for chunk in sorted(chunks, key=first_step):
        batch = chunk.to_record_batch()
        for name in batch.schema.names:
            if ":" in name or name == "step":
                out.setdefault(name, []).extend(batch.column(name).to_pylist())
    return out


def blueprint_rows(path: Path) -> dict[str, dict[str, list]]:
    """entity path -> {column: values} of the recording's (default) blueprint store."""
    reader = RrdReader(path)
    (store,) = reader.blueprints()
    rows: dict[str, dict[str, list]] = {}
    for chunk in reader.stream(store=store).to_chunks():
        batch = chunk.to_record_batch()
        cols = {n: batch.column(n).to_pylist() for n in batch.schema.names if ":" in n}
        rows.setdefault(chunk.entity_path, {}).update(cols)
    return rows


def temporal_steps(path: Path) -> dict[str, set[int]]:
    """entity path -> the set of `step` values it was logged at (temporal chunks only)."""
    steps: dict[str, set[int]] = {}
    for chunk in RrdReader(path).stream().filter(is_static=False).to_chunks():
        batch = chunk.to_record_batch()
        if "step" in batch.schema.names:
            steps.setdefault(chunk.entity_path, set()).update(batch.column("step").to_pylist())
    return steps


def test_one_entity_per_agent_and_target_at_every_step(tmp_path):
    path = tmp_path / "recording.rrd"
    write_run(path, synthetic_run())
    steps = temporal_steps(path)
    for i in range(4):
        assert steps[f"/world/agents/{i}"] == set(range(5)), i
        assert steps[f"/world/agents/{i}/lloyd"] == set(range(5)), i
    for j in range(3):
        assert steps[f"/world/targets/{j}"] == set(range(5)), j
    for name in AGGREGATES:
        expected = set(range(1, 5)) if "trails" in name else set(range(5))
        assert steps[f"/world/{name}"] == expected, name
    world = {p for p in steps if p.startswith("/world/")}
    assert len(world) == 4 * 2 + 3 + len(AGGREGATES)
    for name in ("cost/cost_H", "counts/targets_covered", "counts/connected"):
        assert steps[f"/metrics/{name}"] == set(range(5)), name
    assert steps["/metrics/messages/msgs_ghs_test"] == set(range(5))
    metrics = {p for p in steps if p.startswith("/metrics/")}
    assert len(metrics) == 4  # not the string, the NaN, nor `step`


def test_agent_entity_holds_position_cell_disk_and_lloyd(tmp_path):
    path = tmp_path / "recording.rrd"
    records = synthetic_run()
    write_run(path, records)
    a2 = columns(path, "/world/agents/2")
    assert a2["step"] == [0, 1, 2, 3, 4]
    expected = [[rec["agents"][2]["pos"]] for rec in records]
    np.testing.assert_allclose(a2["Points2D:positions"], expected, rtol=1e-6)
    np.testing.assert_allclose(a2["Ellipses2D:centers"], expected, rtol=1e-6)
    assert a2["Ellipses2D:half_sizes"] == [[[3.0, 3.0]]] * 5
    (strip,) = a2["LineStrips2D:strips"][4]
    cell = records[4]["agents"][2]["cell"]
    np.testing.assert_allclose(strip, [*cell, cell[0]], rtol=1e-6)  # closed: 4 + 1 vertices
    lloyd = columns(path, "/world/agents/2/lloyd")["Points2D:positions"][3]
    agent = records[3]["agents"][2]
    np.testing.assert_allclose(lloyd, [agent["centroid"], agent["goal"]], rtol=1e-6)
    t1 = columns(path, "/world/targets/1")["Points2D:positions"]
    np.testing.assert_allclose(t1, [[[0.3 * k + 1, 0.5]] for k in range(5)], rtol=1e-6)
    cost = columns(path, "/metrics/cost/cost_H")["Scalars:scalars"]
    assert cost == [[10.0], [9.0], [8.0], [7.0], [6.0]]


def test_static_styles_labels_area_and_y_up(tmp_path):
    path = tmp_path / "recording.rrd"
    params = dict(PARAMS, method="static", area=[-5.0, 5.0, -5.0, 5.0])
    records = synthetic_run(n_steps=3)
    for rec in records:
        rec["rect"] = None
    write_run(path, records, params)
    assert columns(path, "/world/agents/3", static=True)["Points2D:labels"] == [["a3"]]
    assert columns(path, "/world/targets/0", static=True)["Points2D:labels"] == [["t0"]]
    lloyd = columns(path, "/world/agents/3/lloyd", static=True)
    assert lloyd["Points2D:colors"] == [[0x1E50DCFF, 0xF08C00FF]]  # blue centroid, orange goal
    assert columns(path, "/world", static=True)["Transform3D:scale"] == [[[1.0, -1.0, 1.0]]]
    area = columns(path, "/world/area", static=True)
    assert area["Boxes2D:centers"] == [[[0.0, 0.0]]]
    assert area["Boxes2D:half_sizes"] == [[[5.0, 5.0]]]
    assert "/world/rect" not in temporal_steps(path)


def test_blueprint_pins_step_flips_y_and_groups_metrics(tmp_path):
    path = tmp_path / "recording.rrd"
    write_run(path, synthetic_run(n_steps=2))
    rows = blueprint_rows(path)
    assert rows["/time_panel"]["TimePanelBlueprint:timeline"] == [["step"]]
    views = {
        r["ViewBlueprint:display_name"][0][0]: (
            r["ViewBlueprint:class_identifier"][0][0],
            r["ViewBlueprint:space_origin"][0][0],
            rows[f"{p}/ViewContents"]["ViewContents:query"][0],
        )
        for p, r in rows.items()
        if "ViewBlueprint:display_name" in r
    }
    assert views.pop("world (y up)") == ("2D", "/", ["+ /world/**"])
    assert views.pop("events") == ("TextLog", "/events", ["$origin/**"])
    expected = {
        title: ("TimeSeries", f"/metrics/{g}", ["$origin/**"])
        for g, (title, _) in METRIC_GROUPS.items()
    }
    assert views == expected and len(expected) == 8
    overrides = {p.split("/overrides")[-1] for p in rows if "/overrides/" in p}
    assert overrides == {"/world/trails/visualizers", "/world/target_trails/visualizers"}
    (ranges,) = rows[next(p for p in rows if p.endswith("/world/trails/visualizers"))][
        "VisibleTimeRanges:ranges"
    ]
    assert ranges == [{"timeline": "step", "range": {"start": None, "end": 0}}]


def test_metric_groups_keep_scales_apart():
    assert metric_path("cost_H") == "metrics/cost/cost_H"
    for name in ("sum_dist_to_center", "mean_dist_to_center", "mst_length", "min_agent_spacing"):
        assert metric_path(name) == f"metrics/distances/{name}"
    for name in ("targets_covered", "boundary_agents", "connected"):
        assert metric_path(name) == f"metrics/counts/{name}"
    assert metric_path("msgs_beacon") == "metrics/messages/msgs_beacon"
    assert metric_path("rects_sent") == "metrics/messages/rects_sent"
    assert metric_path("msgs_lost") == "metrics/transport/msgs_lost"
    assert metric_path("step_wall_ms") == "metrics/timing/step_wall_ms"
    assert metric_path("odd name") == "metrics/other/odd_name"


def test_events_on_the_step_timeline(tmp_path):
    path = tmp_path / "recording.rrd"
    params = dict(PARAMS, sensing_reduced=True, sensing_radius_m=2.5)
    with RerunSink(params, path=path) as sink:
        for rec in synthetic_run(n_steps=3):
            sink.log_step(rec, metrics_row(rec["step"]))
        sink.log_event(1, "warning", "agent:3 lost", kind="faults")
        sink.log_event(1, "INFO", "agent:3 respawned (attempt 1)", kind="faults")
        sink.log_event(2, "error", "run aborted")
        with pytest.raises(ValueError, match="level"):
            sink.log_event(2, "loud", "nope")
        with pytest.raises(ValueError, match="kind"):
            sink.log_event(2, "INFO", "nope", kind="a/b")
    sink.log_event(3, "INFO", "after close: dropped")
    run = columns(path, "/events/run")
    assert run["step"] == [0]
    assert run["TextLog:text"] == [["sensing radius reduced to r/2 = 2.5 m (r < 2s)"]]
    assert run["TextLog:level"] == [["WARN"]]
    faults = columns(path, "/events/faults")
    assert faults["step"] == [1, 1]
    assert faults["TextLog:text"] == [["agent:3 lost"], ["agent:3 respawned (attempt 1)"]]
    assert faults["TextLog:level"] == [["WARN"], ["INFO"]]
    supervisor = columns(path, "/events/supervisor")
    assert (supervisor["step"], supervisor["TextLog:level"]) == ([2], [["ERROR"]])
    assert temporal_steps(path)["/world/agents/0"] == {0, 1, 2}  # events did not move time


def test_no_warning_event_without_reduced_radius(tmp_path):
    path = tmp_path / "recording.rrd"
    write_run(path, synthetic_run(n_steps=1), dict(PARAMS, sensing_reduced=False))
    assert not [p for p in temporal_steps(path) if p.startswith("/events")]


def test_importance_rings_and_rect_cleared(tmp_path):
    path = tmp_path / "recording.rrd"
    records = synthetic_run(n_steps=4)
    records[2]["rect"] = records[3]["rect"] = None
    write_run(path, records, dict(PARAMS, method="importance", density_sigma2=0.25))
    t0 = columns(path, "/world/targets/0")
    assert t0["step"] == [0, 1, 2, 3]
    assert [len(c) for c in t0["Ellipses2D:centers"]] == [3] * 4
    assert t0["Ellipses2D:half_sizes"][0] == [[0.5, 0.5], [1.0, 1.0], [1.5, 1.5]]
    static = columns(path, "/world/targets/0", static=True)
    assert static["Ellipses2D:colors"] == [[0x5A5A5AFF, 0x8C8C8CFF, 0xBEBEBEFF]]
    rows = {}
    rect = columns(path, "/world/rect")
    rows.update(zip(rect["step"], (len(h) for h in rect["Boxes2D:half_sizes"]), strict=True))
    assert rows == {0: 1, 1: 1, 2: 0}  # emptied once, when Q(k) turned null


def test_agents_that_leave_are_emptied_and_trails_follow(tmp_path):
    path = tmp_path / "recording.rrd"
    records = synthetic_run(n_steps=5)
    records[2]["agents"] = [a for a in records[2]["agents"] if a["id"] != 1]
    records[2]["mst_edges"] = [[0, 2], [2, 3]]
    records[2]["targets"] = records[2]["targets"][:2]
    write_run(path, records)
    a1 = columns(path, "/world/agents/1")
    assert a1["step"] == [0, 1, 2, 3, 4]
    assert [len(p) for p in a1["Points2D:positions"]] == [1, 1, 0, 1, 1]
    assert [len(s) for s in a1["LineStrips2D:strips"]] == [1, 1, 0, 1, 1]
    assert [len(p) for p in columns(path, "/world/agents/1/lloyd")["Points2D:positions"]] == [
        2,
        2,
        0,
        2,
        2,
    ]
    t2 = columns(path, "/world/targets/2")["Points2D:positions"]
    assert [len(p) for p in t2] == [1, 1, 0, 1, 1]
    trails = columns(path, "/world/trails")
    for st, co in zip(trails["LineStrips2D:strips"], trails["LineStrips2D:colors"], strict=True):
        assert len(co) == len(st) and all(len(seg) == 2 for seg in st)
    counts = dict(zip(trails["step"], map(len, trails["LineStrips2D:strips"]), strict=True))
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


@pytest.mark.integration
def test_a_distributed_run_with_a_kill_records_the_loss_and_the_respawn(tmp_path):
    """The supervisor's fault handling logs its events on the step timeline of the recording."""
    import subprocess
    import sys

    root = Path(__file__).resolve().parents[1]
    cmd = [sys.executable, "-m", "covtrack", "run", str(root / "scenarios" / "base.toml"),
           "--set", "run.steps=4", "--kill", "agent:2@step:1", "--rerun", "file",
           "--no-progress", "--no-low-latency", "--out", str(tmp_path), "--run-id", "k"]
    subprocess.run(cmd, check=True, capture_output=True, timeout=240)
    rrd = tmp_path / "k" / "recording.rrd"
    faults = columns(rrd, "/events/faults")
    texts = [t for (t,) in faults["TextLog:text"]]
    assert texts[0] == "agent:2 lost (its liveliness token vanished)", texts
    assert texts[1].startswith("agent:2 respawned at (") and texts[1].endswith("the step is redone")
    assert faults["step"][:2] == [1, 1]
    assert [lv for (lv,) in faults["TextLog:level"]][:2] == ["WARN", "INFO"]
    # the same real recording: one entity per agent and target at every step, step pinned
    steps = temporal_steps(rrd)
    assert {p for p in steps if p.count("/") == 3 and p.startswith("/world/")} == (
        {f"/world/agents/{i}" for i in range(6)} | {f"/world/targets/{t}" for t in range(12)})
    assert all(steps[f"/world/agents/{i}"] == {0, 1, 2, 3} for i in range(6))
    assert len(columns(rrd, "/world/agents/2")["Points2D:positions"]) == 4  # the respawned one
    assert blueprint_rows(rrd)["/time_panel"]["TimePanelBlueprint:timeline"] == [["step"]]
    assert "/events/run" not in steps  # it completed: no end event


def test_dropped_processes_and_an_unfinished_end_are_events(tmp_path):
    """What the supervisor knows only at the end: the processes dropped, how the run ended."""
    from covtrack.common.centralized import initial_state, simulate_step
    from covtrack.common.control.lloyd import Params
    from covtrack.common.scenario.schema import load
    from covtrack.supervisor.output.recorder import Recorder

    root = Path(__file__).resolve().parents[1]
    sc = load(root / "scenarios" / "base.toml", ["run.steps=3"])
    params = Params.from_scenario(sc)
    rec = Recorder(tmp_path / "r", sc, params, "distributed", rerun="file")
    state = initial_state(sc)
    for _ in range(2):
        record, state = simulate_step(sc, params, state)
        rec.step(record, {}, 0.0)
    rec.finish("aborted", {"faults": {"dropped": [{"process": "agent:5", "step": 1}]}},
               error="step 2 did not complete within 60 s")
    rrd = tmp_path / "r" / "recording.rrd"
    faults, run = columns(rrd, "/events/faults"), columns(rrd, "/events/run")
    assert faults["step"] == [1] and faults["TextLog:level"] == [["WARN"]]
    assert faults["TextLog:text"] == [["agent:5 dropped: the run goes on without it "
                                       "(policy drop)"]]
    assert run["step"] == [2] and run["TextLog:level"] == [["ERROR"]]
    assert run["TextLog:text"] == [["run aborted at step 2: step 2 did not complete within 60 s"]]


def test_network_model_shows_who_heard_which_target_and_the_unknown_ones(tmp_path):
    records = synthetic_run(n_steps=3)
    for rec in records:  # agent 0 hears target 0; its tree knows 0 and 1; target 2 is unknown
        for a in rec["agents"]:
            a["heard_targets"] = [0] if a["id"] == 0 else []
            a["known_targets"] = [0, 1]
    path = tmp_path / "recording.rrd"
    write_run(path, records)
    heard = columns(path, "/world/heard")
    strips = heard["LineStrips2D:strips"]
    assert len(strips) == 3 and all(len(s) == 1 for s in strips)  # one link per step
    first = records[0]
    assert np.allclose(strips[0][0], [first["agents"][0]["pos"], first["targets"][0]["pos"]])
    unknown = columns(path, "/world/unknown_targets")["Points2D:positions"]  # float32 in rerun
    assert np.allclose([np.asarray(p) for p in unknown],
                       [[rec["targets"][2]["pos"]] for rec in records])
    labels = columns(path, "/world/known_by")["Points2D:labels"]
    assert labels == [["t0: a0-a3", "t1: a0-a3"]] * 3  # every agent's tree knew 0 and 1
    plain = tmp_path / "service.rrd"
    write_run(plain, synthetic_run(n_steps=3))
    assert "/world/heard" not in temporal_steps(plain)  # the service model logs none of it


def test_network_model_names_the_agents_that_knew_each_target(tmp_path):
    records = synthetic_run(n_steps=2, n_agents=5)
    for rec in records:  # two trees: agents 0, 1, 3 knew target 0, agents 2, 4 knew 0 and 2
        for a in rec["agents"]:
            a["heard_targets"] = []
            a["known_targets"] = [0] if a["id"] in (0, 1, 3) else [0, 2]
    write_run(tmp_path / "recording.rrd", records)
    known = columns(tmp_path / "recording.rrd", "/world/known_by")
    assert known["Points2D:labels"] == [["t0: a0-a4", "t2: a2, a4"]] * 2
    assert np.allclose([np.asarray(p) for p in known["Points2D:positions"]],
                       [[rec["targets"][0]["pos"], rec["targets"][2]["pos"]] for rec in records])
