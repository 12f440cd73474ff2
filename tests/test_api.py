"""The Python API (covtrack.simulate, open_run, Run): the CLI's run, arrays and tables."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import covtrack
from covtrack.api import load_scenario
from covtrack.common.scenario.schema import ScenarioError
from covtrack.supervisor.output.compare import compare_runs

ROOT = Path(__file__).resolve().parents[1]
BASE = ROOT / "scenarios" / "base.toml"


@pytest.fixture(scope="module")
def api_run(tmp_path_factory) -> covtrack.Run:
    out = tmp_path_factory.mktemp("api")
    return covtrack.simulate(BASE, {"run.steps": 6}, out=out, run_id="api")


def test_api_run_equals_the_cli_run(api_run, tmp_path):
    cmd = [sys.executable, "-m", "covtrack", "run", str(BASE), "--centralized", "--rerun", "off",
           "--no-progress", "--set", "run.steps=6", "--out", str(tmp_path), "--run-id", "cli"]
    subprocess.run(cmd, check=True, capture_output=True, timeout=120)
    assert compare_runs(api_run.path, tmp_path / "cli", tol=0.0) == []
    cli = json.loads((tmp_path / "cli" / "summary.json").read_text())
    assert cli["params"] == api_run.summary["params"]


def test_run_exposes_metrics_and_positions_as_arrays(api_run):
    assert api_run.outcome == "completed"
    assert api_run.metrics["step"].tolist() == [0, 1, 2, 3, 4, 5]
    pos = api_run.positions("agents")
    assert pos.shape == (6, 6, 2)
    first = api_run.steps[0]["agents"]
    np.testing.assert_array_equal(pos[0], [a["pos"] for a in sorted(first, key=lambda a: a["id"])])
    assert api_run.positions("targets").shape == (6, 12, 2)
    with pytest.raises(ValueError, match="kind"):
        api_run.positions("robots")


def test_records_are_one_flat_row_per_robot_and_step(api_run):
    rows = api_run.records()
    assert len(rows) == 6 * (6 + 12)
    agent = next(r for r in rows if r["kind"] == "agent" and r["step"] == 2 and r["id"] == 3)
    rec = api_run.steps[2]["agents"][3]
    assert (agent["x"], agent["y"]) == tuple(rec["pos"])
    assert (agent["goal_x"], agent["goal_y"]) == tuple(rec["goal"])
    assert agent["boundary"] is rec["boundary"]
    target = next(r for r in rows if r["kind"] == "target")
    assert target["centroid_x"] is None and not math.isnan(target["x"])


def test_open_run_reads_back_the_same_run(api_run):
    again = covtrack.open_run(api_run.path)
    assert again.steps == api_run.steps and again.summary == api_run.summary


def test_open_run_of_a_non_run_directory_names_the_file(tmp_path):
    with pytest.raises(ScenarioError, match=r"summary\.json: no such file"):
        covtrack.open_run(tmp_path)


def test_faults_and_overrides_reach_the_scenario(tmp_path):
    sc = load_scenario(BASE, ["run.steps=7"], {"loss": 0.25, "seed": 3})
    assert sc.run.steps == 7 and sc.faults.loss == 0.25 and sc.faults.seed == 3
    with pytest.raises(ValueError, match="mode"):
        covtrack.simulate(BASE, mode="quantum", out=tmp_path)


def test_importing_covtrack_does_not_import_the_api():
    code = "import sys, covtrack.agent.main; print('covtrack.api' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_api_sweep_runs_the_cases_a_run_with_their_overrides_repeats(tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text(f'[sweep]\nname = "a"\nbase = "{BASE}"\nsteps = 3\n'
                    'metric = "cost_H"\nset = ["agents.noise_std_m=0.1"]\n'
                    '[vary]\nkey = "agents.sensing_radius_m"\nvalues = [2.5, 3.0]\n')
    s = covtrack.sweep(spec, out=tmp_path / "out", seeds=[4, 9], workers=1)
    assert [(c["value"], c["seed"]) for c in s["cases"]] == [(2.5, 4), (2.5, 9), (3.0, 4),
                                                              (3.0, 9)]
    case = s["cases"][1]
    again = covtrack.simulate(BASE, case["overrides"], out=tmp_path, run_id="again")
    assert compare_runs(Path(s["path"]) / case["run_dir"], again.path, tol=0.0) == []
    other = Path(s["path"]) / s["cases"][0]["run_dir"]
    assert compare_runs(other, again.path) != []  # the seed matters: the noise differs


def test_to_pandas_gives_the_documented_column_types(api_run):
    pd = pytest.importorskip("pandas")
    frames = api_run.to_pandas()
    m, p = frames["metrics"], frames["positions"]
    assert len(m) == 6 and len(p) == 6 * (6 + 12)
    assert m["step"].dtype == "int64" and m["targets_covered"].dtype == "int64"
    assert m["connected"].dtype == bool and m["cost_H"].dtype == "float64"
    assert (p["step"].dtype, p["id"].dtype) == ("int64", "int64")
    assert str(p["boundary"].dtype) == "boolean" and str(p["covered"].dtype) == "boolean"
    assert str(p["n_voronoi"].dtype) == "Int64" and p["heading"].dtype == "float64"
    targets, agents = p[p["kind"] == "target"], p[p["kind"] == "agent"]
    assert targets["boundary"].isna().all() and agents["covered"].isna().all()
    assert not agents["n_mst"].isna().any() and agents["centroid_x"].notna().all()
    per_step = targets.groupby("step")["covered"].sum().astype(int).tolist()
    assert per_step == m["targets_covered"].tolist()  # the table agrees with metrics.csv
    assert isinstance(pd.read_csv(api_run.path / "positions.csv"), pd.DataFrame)


def test_to_pandas_without_pandas_says_how_to_get_it(api_run, monkeypatch):
    monkeypatch.setitem(sys.modules, "pandas", None)  # import pandas now raises ImportError
    with pytest.raises(ImportError, match="pip install pandas"):
        api_run.to_pandas()


def test_plot_draws_a_runs_figures_again_in_the_formats_asked(api_run):
    plots = api_run.path / "plots"
    for f in plots.iterdir():
        f.unlink()
    written = covtrack.plot(api_run.path, formats="svg")
    assert [p.name for p in written] == ["final_layout.png", "final_layout.svg",
                                         "trajectories.png", "trajectories.svg",
                                         "metrics.png", "metrics.svg",
                                         "diagnostics.png", "diagnostics.svg"]
    assert sorted(p.name for p in plots.iterdir()) == sorted(p.name for p in written)
    assert api_run.plot() == [plots / "final_layout.png", plots / "trajectories.png",
                              plots / "metrics.png", plots / "diagnostics.png"]
    with pytest.raises(ValueError, match="unknown format 'gif'"):
        covtrack.plot(api_run, formats="gif")
