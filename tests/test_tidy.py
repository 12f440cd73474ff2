"""The tidy outputs (supervisor/output/tidy.py): typed metrics.csv cells, the long positions.csv
against steps.jsonl, and positions.csv made consistent again when a run is resumed."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

import covtrack
from covtrack.common.centralized import initial_state, simulate_step
from covtrack.common.control.lloyd import Params
from covtrack.common.scenario.schema import ScenarioError, load
from covtrack.supervisor.output import tidy
from covtrack.supervisor.output.readers import read_metrics, read_positions, read_steps
from covtrack.supervisor.output.recorder import Recorder
from covtrack.supervisor.output.rundir import metric_columns

ROOT = Path(__file__).resolve().parents[1]
BASE = ROOT / "scenarios" / "base.toml"


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> covtrack.Run:
    out = tmp_path_factory.mktemp("tidy")
    return covtrack.simulate(BASE, {"run.steps": 5, "agents.kinematics": "unicycle"}, out=out,
                             run_id="u")


def _cells(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_metrics_cells_are_written_as_their_types(run):
    cells = _cells(run.path / "metrics.csv")
    assert {c["connected"] for c in cells} <= {"true", "false"}
    assert [c["targets_covered"] for c in cells] == [
        str(int(v)) for v in run.metrics["targets_covered"]]
    for c in cells:
        for name in ("step", "boundary_agents", "targets_covered", "tree_components"):
            assert c[name].isdigit(), (name, c[name])
        assert "." in c["cost_H"]
    assert not [c for c in cells[0] if c.startswith(("msgs_", "rects_"))]  # centralised
    m = run.metrics
    assert m["connected"].dtype == bool and m["targets_covered"].dtype.kind == "i"
    assert m["cost_H"].dtype == float and m["step"].tolist() == [0, 1, 2, 3, 4]
    assert run.summary["final"]["connected"] is True
    assert isinstance(run.summary["final"]["targets_covered"], int)


def test_plain_pandas_read_csv_gives_the_documented_types(run):
    pd = pytest.importorskip("pandas")  # the dev extra has it
    metrics = pd.read_csv(run.path / "metrics.csv")
    assert list(metrics.columns) == list(metric_columns("centralized"))
    for name, dtype in metrics.dtypes.items():
        kind = tidy.column_type(name)
        assert dtype == {int: "int64", bool: "bool", float: "float64"}[kind], (name, dtype)
    assert metrics["divergence_m"].isna().all() and metrics["cost_H"].notna().all()
    positions = pd.read_csv(run.path / "positions.csv")
    empty_cells = {"centroid_x", "centroid_y", "goal_x", "goal_y", "boundary", "n_voronoi",
                   "n_mst", "heading", "covered"}
    for name, dtype in positions.dtypes.items():
        kind = tidy.POSITION_TYPES.get(name, float)
        if name in ("boundary", "covered"):  # empty on the other kind's rows: pandas can't
            assert dtype == "object", (name, dtype)
        elif kind is int and name in empty_cells:  # n_voronoi, n_mst: NaN on target rows
            assert dtype == "float64", (name, dtype)
        else:
            assert dtype == {int: "int64", float: "float64", str: positions["kind"].dtype}[
                kind], (name, dtype)
    nullable = pd.read_csv(run.path / "positions.csv", dtype={
        "boundary": "boolean", "covered": "boolean", "n_voronoi": "Int64", "n_mst": "Int64"})
    targets = nullable["kind"] == "target"
    assert nullable["covered"][targets].notna().all() and nullable["covered"][~targets].isna().all()
    assert nullable["boundary"][~targets].notna().all()
    assert int(nullable["covered"].sum()) == int(metrics["targets_covered"].sum())


def _strict(text: str):
    """json.loads that refuses NaN / Infinity, as JSON (RFC 8259) and JavaScript do."""
    def refuse(name):
        raise ValueError(f"not JSON: {name}")
    return json.loads(text, parse_constant=refuse)


def test_summary_json_is_strict_json_with_null_for_undefined_values(run):
    summary = _strict((run.path / "summary.json").read_text())
    assert summary["final"]["divergence_m"] is None  # reliable delivery: empty in metrics.csv
    assert summary["final"]["beacons_missing"] is None  # no network model
    assert [c["divergence_m"] for c in _cells(run.path / "metrics.csv")] == [""] * 5
    assert isinstance(summary["final"]["cost_H"], float)


def test_positions_csv_is_steps_jsonl_in_long_form(run):
    rows = read_positions(run.path)
    steps = read_steps(run.path)
    assert len(rows) == 5 * (6 + 12)
    assert [r["step"] for r in rows] == [k for k in range(5) for _ in range(18)]
    covered = {}
    for r in rows:
        rec = steps[r["step"]]
        if r["kind"] == "agent":
            a = next(a for a in rec["agents"] if a["id"] == r["id"])
            assert (r["x"], r["y"], r["goal_x"], r["goal_y"]) == (*a["pos"], *a["goal"])
            assert (r["centroid_x"], r["centroid_y"]) == tuple(a["centroid"])
            assert (r["boundary"], r["n_voronoi"], r["n_mst"]) == (
                a["boundary"], len(a["voronoi"]), len(a["mst"]))
            assert r["heading"] == a["heading"] and r["covered"] is None
        else:
            t = next(t for t in rec["targets"] if t["id"] == r["id"])
            assert (r["x"], r["y"]) == tuple(t["pos"])
            assert r["centroid_x"] is r["boundary"] is r["heading"] is None
            covered[r["step"]] = covered.get(r["step"], 0) + r["covered"]
    assert [covered[k] for k in range(5)] == run.metrics["targets_covered"].tolist()
    assert max(covered.values()) > 0  # the check is not all-false


def test_the_api_table_and_records_are_the_file(run):
    assert run.records() == read_positions(run.path)
    table = run.positions_table()
    assert list(table) == list(tidy.POSITION_COLUMNS)
    assert table["step"].dtype.kind == "i" and table["kind"][0] == "agent"
    targets = table["kind"] == "target"
    assert np.isnan(table["centroid_x"][targets]).all()
    assert not np.isnan(table["centroid_x"][~targets]).any()
    assert int(table["covered"][targets].sum()) == int(run.metrics["targets_covered"].sum())


def test_a_run_without_positions_csv_gets_the_same_records_from_steps(run, tmp_path):
    import shutil

    old = tmp_path / "old"
    shutil.copytree(run.path, old)
    (old / "positions.csv").unlink()
    assert covtrack.open_run(old).records() == run.records()


def test_parse_cell_reads_what_cell_writes():
    for v in (True, False, 0, 12, -3, 0.1, 1e-300, 2.5, None):
        assert tidy.parse_cell(tidy.cell(v)) == v
        assert type(tidy.parse_cell(tidy.cell(v))) is type(v)
    assert tidy.cell(math.nan) == "" and (tidy.cell(math.inf), tidy.cell(-math.inf)) == (
        "inf", "-inf")
    assert math.isnan(tidy.parse_cell("nan"))  # an older run's undefined value
    assert tidy.parse_cell("12.0") == 12.0 and isinstance(tidy.parse_cell("12.0"), float)
    with pytest.raises(ValueError):
        tidy.parse_cell("twelve")


def test_typed_keeps_an_undefined_count_and_types_the_rest():
    row = tidy.typed({"step": 3.0, "targets_covered": 12.0, "connected": 0.0, "cost_H": 1.0,
                      "msgs_Ghs": 7, "boundary_agents": math.nan})
    assert row["step"] == 3 and type(row["step"]) is int
    assert type(row["targets_covered"]) is int and row["connected"] is False
    assert type(row["cost_H"]) is float and type(row["msgs_Ghs"]) is int
    assert math.isnan(row["boundary_agents"])


def test_an_empty_metrics_cell_is_read_as_nan(tmp_path):
    (tmp_path / "metrics.csv").write_text("step,cost_H,connected\n0,,true\n1,nan,false\n")
    rows = read_metrics(tmp_path)
    assert [r["step"] for r in rows] == [0, 1] and [r["connected"] for r in rows] == [True, False]
    assert all(math.isnan(r["cost_H"]) for r in rows)


def test_an_older_float_metrics_file_is_still_read(tmp_path):
    (tmp_path / "metrics.csv").write_text("step,targets_covered,connected\n0,12.0,1.0\n")
    assert read_metrics(tmp_path) == [{"step": 0, "targets_covered": 12.0, "connected": 1.0}]
    (tmp_path / "metrics.csv").write_text("step,connected\n0,maybe\n")
    with pytest.raises(ScenarioError, match=r"metrics\.csv: line 2: not a row of numbers"):
        read_metrics(tmp_path)


def test_resume_writes_positions_csv_again_from_the_complete_records(tmp_path):
    """A run directory cut back to 2 records with a torn positions.csv (or none): the resumed
    recorder rewrites it from those records, then appends the next steps as usual."""
    sc = load(BASE, ["run.steps=4"])
    params = Params.from_scenario(sc)
    rec = Recorder(tmp_path, sc, params, "distributed", rerun="off")
    state, records = initial_state(sc), []
    for _ in range(4):
        record, state = simulate_step(sc, params, state)
        records.append(record)
    for record in records[:3]:
        rec.step(record, {}, 0.0)
    rec.run.close()
    full = (tmp_path / "positions.csv").read_text()
    lines = (tmp_path / "steps.jsonl").read_text().splitlines(keepends=True)
    (tmp_path / "steps.jsonl").write_text("".join(lines[:2]))  # as resume leaves it
    for torn in (full[: len(full) - 30], None):
        if torn is None:
            (tmp_path / "positions.csv").unlink()
        else:
            (tmp_path / "positions.csv").write_text(torn)
        again = Recorder(tmp_path, sc, params, "distributed", rerun="off", resume=True)
        assert [r["step"] for r in read_positions(tmp_path)] == [0] * 18 + [1] * 18
        again.run.close()
    again = Recorder(tmp_path, sc, params, "distributed", rerun="off", resume=True)
    for record in records[2:]:
        again.step(record, {}, 0.0)
    again.finish("completed")
    assert (tmp_path / "positions.csv").read_text().startswith(full)
    assert len(read_positions(tmp_path)) == 4 * 18
