"""docs/outputs.md against real run directories, both ways: every metrics.csv and positions.csv
column, every summary.json key and every steps.jsonl key is documented there, and everything
documented there is written (one short centralised run with unicycles and best-effort delivery,
one short distributed run in the network information model)."""

from __future__ import annotations

import csv
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from covtrack.common.metrics import REGISTRY
from covtrack.supervisor.output.rundir import COLUMNS, MESSAGE_COLUMNS, metric_columns
from covtrack.supervisor.output.tidy import POSITION_COLUMNS
from tests.support.doctables import doc_tables

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "outputs.md"
CLI = [sys.executable, "-m", "covtrack"]
# summary.json objects whose keys are metrics.csv columns, checked against the columns instead
BY_COLUMN = ("final", "totals")


def _doc_tables() -> dict[str, dict[str, list[str]]]:
    """{file: {key: [other cells]}} from the tables under each '## `file`' heading."""
    return doc_tables(DOC, r"##\s+`([^`]+)`\s*")


def _keys(obj, prefix: str = "", skip: tuple[str, ...] = ()) -> set[str]:
    """Every key path of a JSON value: ``a.b`` for nested objects, ``a[].b`` inside lists of
    objects; the values of the keys in ``skip`` are not entered."""
    out: set[str] = set()
    if isinstance(obj, dict):
        for k, v in obj.items():
            path = f"{prefix}.{k}" if prefix else k
            out.add(path)
            if path not in skip:
                out |= _keys(v, path, skip)
    elif isinstance(obj, list):
        for item in obj:
            if isinstance(item, dict):
                out |= _keys(item, f"{prefix}[]", skip)
    return out


def _run(out: Path, run_id: str, *args: str) -> Path:
    res = subprocess.run(
        [*CLI, "run", "scenarios/base.toml", "--out", str(out), "--run-id", run_id,
         "--rerun", "off", "--no-progress", *args],
        capture_output=True, text=True, timeout=240, cwd=ROOT)
    assert res.returncode == 0, res.stderr
    return out / run_id


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, Path]:
    out = tmp_path_factory.mktemp("runs")
    small = ["--set", "run.steps=2", "--set", "agents.positions=[[-9.0, -2.5], [-9.0, 0.0]]",
             "--set", "targets.formation.rows=1", "--set", "targets.formation.cols=2"]
    with pytest.MonkeyPatch.context() as mp:  # test_the_documented_files_are_written looks
        mp.setenv("COVTRACK_PLOTS", "on")  # at their plots (tests/conftest.py)
        central = _run(out, "central", "--centralized", "--set", "run.steps=3",
                       "--set", 'agents.kinematics="unicycle"', "--delivery", "best-effort")
        dist = _run(out, "dist", *small, "--set", "tracking.information=network")
    return {"centralized": central, "distributed": dist}


def _summary(run: Path) -> dict:
    return json.loads((run / "summary.json").read_text())


def test_documented_columns_are_the_code_columns_in_order():
    assert list(_doc_tables()["metrics.csv"]) == list(COLUMNS)


def test_every_table_row_has_every_cell_filled():
    for name, rows in _doc_tables().items():
        for key, cells in rows.items():
            assert all(cells), f"{name}: {key}: fill every column"


def test_the_columns_documented_as_distributed_only_are_the_message_counters():
    doc = _doc_tables()["metrics.csv"]
    assert {cells[0] for cells in doc.values()} == {"all", "distributed"}
    assert [c for c, cells in doc.items() if cells[0] == "distributed"] == list(MESSAGE_COLUMNS)
    assert [c for c, cells in doc.items() if cells[0] == "all"] == list(
        metric_columns("centralized"))


@pytest.mark.integration
def test_metrics_csv_header_equals_the_documented_columns(runs):
    doc = _doc_tables()["metrics.csv"]
    every_run = [c for c, cells in doc.items() if cells[0] == "all"]
    for mode, expected in (("centralized", every_run), ("distributed", list(doc))):
        with open(runs[mode] / "metrics.csv", newline="") as f:
            header = next(csv.reader(f))
        assert header == expected, mode
    assert not any(c.startswith(("msgs_", "rects_")) for c in every_run)


@pytest.mark.integration
def test_a_distributed_runs_message_columns_read_as_integers_by_pandas(runs):
    pd = pytest.importorskip("pandas")  # the dev extra has it
    dist = pd.read_csv(runs["distributed"] / "metrics.csv")
    for c in MESSAGE_COLUMNS:
        assert dist[c].dtype == "int64", c
    assert dist["msgs_Done"].tolist() == [2, 2] and dist["connected"].dtype == bool
    central = pd.read_csv(runs["centralized"] / "metrics.csv")
    assert not set(MESSAGE_COLUMNS) & set(central.columns)
    assert central["divergence_m"].dtype == "float64"  # best effort: a number at every step
    assert central["connected"].dtype == bool


@pytest.mark.integration
def test_positions_csv_header_equals_the_documented_columns(runs):
    assert list(_doc_tables()["positions.csv"]) == list(POSITION_COLUMNS)
    for mode, run in runs.items():
        with open(run / "positions.csv", newline="") as f:
            header = next(csv.reader(f))
        assert header == list(POSITION_COLUMNS), mode


@pytest.mark.integration
def test_steps_jsonl_keys_equal_the_documented_keys_both_ways(runs):
    seen: set[str] = set()
    for run in runs.values():
        lines = (run / "steps.jsonl").read_text().splitlines()
        assert lines
        for line in lines:
            seen |= _keys(json.loads(line))
    documented = set(_doc_tables()["steps.jsonl"])
    assert seen - documented == set(), "written but not documented"
    assert documented - seen == set(), "documented but not written"


@pytest.mark.integration
def test_summary_keys_equal_the_documented_keys_both_ways(runs):
    doc = _doc_tables()["summary.json"]
    assert {cells[0] for cells in doc.values()} == {"all", "distributed"}
    every_run = {k for k, cells in doc.items() if cells[0] == "all"}
    central = _keys(_summary(runs["centralized"]), skip=BY_COLUMN)
    dist = _keys(_summary(runs["distributed"]), skip=BY_COLUMN)
    assert central == every_run, "centralised run vs the keys marked 'all'"
    assert dist - set(doc) == set(), "written but not documented"
    assert set(doc) - dist == set(), "documented but not written by a distributed run"


@pytest.mark.integration
def test_final_and_totals_hold_metrics_columns(runs):
    central, dist = _summary(runs["centralized"]), _summary(runs["distributed"])
    assert set(central["final"]) == {*REGISTRY, "divergence_m", "boundary_agents", "step_wall_ms"}
    assert central["totals"] == {}
    counters = {c for c in COLUMNS if c.startswith("msgs_")} | {"rects_sent"}
    assert set(dist["final"]) <= set(COLUMNS) - {"step", "msgs_Stop"}
    assert {"msgs_AgentPos", "msgs_Ghs", "msgs_Done", "rects_sent"} <= set(dist["final"])
    assert set(dist["totals"]) <= counters - {"msgs_Stop"}
    assert dist["totals"]["msgs_AgentPos"] == 2 * 2 * 1  # 2 steps, 2 agents, 1 peer each
    assert dist["totals"]["msgs_Done"] == 2 * 2


@pytest.mark.integration
def test_the_documented_files_are_written(runs):
    plots = re.findall(r"^- `([a-z_]+\.png)`", DOC.read_text(), flags=re.M)
    assert plots == ["final_layout.png", "trajectories.png", "metrics.png", "diagnostics.png"]
    for mode, run in runs.items():
        assert _summary(run)["plots"] == plots, mode
        for name in ("scenario.toml", "steps.jsonl", "metrics.csv", "positions.csv",
                     *(f"plots/{p}" for p in plots)):
            assert (run / name).stat().st_size > 0, f"{mode}: {name}"
    assert not (runs["centralized"] / "logs").exists()
    logs = sorted(p.name for p in (runs["distributed"] / "logs").iterdir())
    assert logs == ["agent-0.log", "agent-1.log", "forkserver.log", "router.log", "target-0.log",
                    "target-1.log"]
