"""The Python API (covtrack.simulate, sweep, compare, plot, open_run, resume; Run, Sweep): the
CLI's runs, tables and errors."""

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
    return covtrack.simulate(BASE, {"run.steps": 6}, out=out, run_id="api", rerun="off",
                             progress=False)


def test_api_run_equals_the_cli_run(api_run, tmp_path):
    cmd = [sys.executable, "-m", "covtrack", "run", str(BASE), "--centralized", "--rerun", "off",
           "--no-progress", "--set", "run.steps=6", "--out", str(tmp_path), "--run-id", "cli"]
    subprocess.run(cmd, check=True, capture_output=True, timeout=120)
    assert compare_runs(api_run.path, tmp_path / "cli", tol=0.0) == []
    cli = json.loads((tmp_path / "cli" / "summary.json").read_text())
    assert cli["params"] == api_run.summary["params"]


def test_run_exposes_metrics_as_a_table_and_trajectories_as_arrays(api_run):
    assert api_run.outcome == "completed"
    assert api_run.metrics["step"].tolist() == [0, 1, 2, 3, 4, 5]
    pos = api_run.trajectories("agents")
    assert pos.shape == (6, 6, 2)
    first = api_run.steps[0]["agents"]
    np.testing.assert_array_equal(pos[0], [a["pos"] for a in sorted(first, key=lambda a: a["id"])])
    assert api_run.trajectories("targets").shape == (6, 12, 2)
    with pytest.raises(covtrack.UsageError, match="^kind: "):
        api_run.trajectories("robots")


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
    with pytest.raises(covtrack.UsageError, match=r"^path: .*summary\.json: no such file"):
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
    s = covtrack.sweep(spec, out=tmp_path / "out", seeds=[4, 9], workers=1, progress=False)
    assert [(c["value"], c["seed"]) for c in s.cases] == [(2.5, 4), (2.5, 9), (3.0, 4),
                                                           (3.0, 9)]
    case = s.cases[1]
    again = covtrack.simulate(BASE, case["overrides"], out=tmp_path, run_id="again",
                              rerun="off", progress=False)
    assert compare_runs(s.path / case["run_dir"], again.path, tol=0.0) == []
    assert s.run(1).steps == again.steps
    other = s.path / s.cases[0]["run_dir"]
    assert compare_runs(other, again.path) != []  # the seed matters: the noise differs
    assert s.warnings == []  # the seeds reach the noise: no warning
    table = s.table  # the sweep's CSV: one row per case and seed, a column per varied key
    assert len(table) == 4 and table["agents.sensing_radius_m"].tolist() == [2.5, 2.5, 3.0, 3.0]
    assert table["seed"].tolist() == [4, 9, 4, 9]
    assert str(table["final_connected"].dtype) == "boolean"  # nullable: a failed case's is empty
    assert table["final_cost_H"].dtype == "float64"
    assert "Sweep('a', centralized, 4 cases (4 completed), keys agents.sensing_radius_m" \
        in repr(s)
    assert "<table" in s._repr_html_()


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


def test_a_shipped_name_and_overrides_resolve_as_the_cli_does(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # no scenarios/ folder here: "base" is the shipped one
    run = covtrack.simulate("base", {"run.steps": 2}, out=tmp_path / "o", run_id="named",
                            rerun="off", progress=False)
    assert run.name == "base" and len(run.steps) == 2 and run.outcome == "completed"


def test_out_none_keeps_a_centralised_run_in_memory(api_run, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    mem = covtrack.simulate(BASE, {"run.steps": 6}, out=None, progress=False)
    assert list(tmp_path.iterdir()) == []  # no ./runs, nothing else
    assert mem.path is None and mem.steps == api_run.steps
    assert mem.positions.equals(api_run.positions)
    wall = ["step_wall_ms"]
    assert mem.metrics.drop(columns=wall).equals(api_run.metrics.drop(columns=wall))
    assert "in memory" in repr(mem) and mem.summary["plots"] == []
    with pytest.raises(covtrack.UsageError, match="^run_a: a run kept in memory"):
        covtrack.compare(mem, api_run)
    with pytest.raises(covtrack.UsageError, match="^out: None keeps a run in memory, which "
                                                  "only a centralised run can"):
        covtrack.simulate(BASE, out=None, mode="distributed")


@pytest.mark.parametrize("kwargs, starts", [
    ({"loss": 1.5}, "loss: "),
    ({"lossy": 0.1}, "lossy: not a parameter of simulate; did you mean loss?"),
    ({"kill": ["agent:99@step:1"]}, "kill: "),
    ({"overrides": ["run.steps"]}, "overrides: expected KEY=VALUE, got 'run.steps'"),
    ({"overrides": {"agents.sensign_radius_m": 2.5}}, "overrides: "),
    ({"scenario": "bse"}, "scenario: bse: file not found; did you mean"),
    ({"step_timeout": -1.0}, "step_timeout: must be a finite number > 0"),
    ({"connect_timeout_ms": 0}, "connect_timeout_ms: must be a finite number > 0"),
    ({"lease_ms": 5}, "lease_ms: must be in [100, "),
    ({"run_id": "a/b"}, "run_id: "),
    ({"mode": "quantum"}, "mode: expected one of 'centralized', 'distributed', got 'quantum'"),
    ({"rerun": "tape"}, "rerun: expected one of "),
    ({"rerun_connect": "rerun+http://x"}, "rerun_connect: needs rerun='connect'"),
    ({"zenoh_config": "/nonexistent.json5"}, "zenoh_config: /nonexistent.json5: not a readable"),
])
def test_a_bad_argument_is_a_usage_error_naming_the_parameter(kwargs, starts, tmp_path):
    args = {"scenario": BASE, "overrides": {"run.steps": 3}, **kwargs}
    with pytest.raises(covtrack.UsageError) as err:
        covtrack.simulate(args.pop("scenario"), args.pop("overrides"), out=tmp_path, **args)
    assert str(err.value).startswith(starts), str(err.value)
    assert isinstance(err.value, ValueError) and isinstance(err.value, covtrack.ScenarioError)
    assert list(tmp_path.iterdir()) == []  # refused before anything is written


def test_a_run_prints_its_scenario_mode_steps_outcome_and_final_metrics(api_run):
    text = repr(api_run)
    final = api_run.summary["final"]
    assert text.startswith("Run('base', centralized, 6 steps, completed; ")
    assert f"targets_covered={final['targets_covered']}" in text
    assert f"cost_H={final['cost_H']:.4g}" in text and str(api_run.path) in text
    page = api_run._repr_html_()
    assert page.startswith("<table>") and "<td>completed</td>" in page


def test_compare_gives_equal_and_the_differences(api_run, tmp_path):
    same = covtrack.compare(api_run, api_run.path, tol=0.0)
    assert same.equal and same.differences == [] and same.parameters == [] and bool(same)
    other = covtrack.simulate(BASE, {"run.steps": 6, "agents.sensing_radius_m": 2.9},
                              out=tmp_path, run_id="other", rerun="off", progress=False)
    diff = covtrack.compare(api_run, other)
    cli = subprocess.run([sys.executable, "-m", "covtrack", "compare", str(api_run.path),
                          str(other.path)], capture_output=True, text=True, timeout=120)
    assert not diff.equal and cli.returncode == 1
    assert cli.stdout.strip().endswith(f"{len(diff.differences)} differences")
    assert diff.differences == compare_runs(api_run.path, other.path)
    assert any(p.startswith("agents.sensing_radius_m") for p in diff.parameters)
    with pytest.raises(covtrack.UsageError, match="^tol: "):
        covtrack.compare(api_run, other, tol=-1)
    with pytest.raises(covtrack.UsageError, match="^run_b: .*not a run directory"):
        covtrack.compare(api_run, tmp_path)


def test_resume_of_a_folder_that_is_no_run_names_the_parameter(tmp_path):
    with pytest.raises(covtrack.UsageError, match="^run_dir: .*not a run directory"):
        covtrack.resume(tmp_path)


def test_a_centralised_api_run_lists_the_flags_that_change_nothing(tmp_path, capsys):
    run = covtrack.simulate(BASE, {"run.steps": 2}, out=None, progress=False,
                            kill=["agent:1@step:1"], loss=0.1, open=True)
    err = capsys.readouterr().err
    starts = ("--kill / faults.kill ['agent:1@step:1']: ",
              "link faults (faults.loss = 0.1) under reliable delivery: ", "--open: ")
    assert len(run.warnings) == 3
    assert all(w.startswith(s) for w, s in zip(run.warnings, starts, strict=True))
    assert all(f"covtrack: warning: {w}\n" in err for w in run.warnings)


def test_the_api_names_the_cli_verbs():
    for name in ("simulate", "sweep", "compare", "plot", "open_run", "resume", "scenarios",
                 "view", "export", "Run", "Sweep",
                 "Comparison", "RunOptions", "UsageError", "ScenarioError"):
        assert getattr(covtrack, name) is getattr(covtrack.api, name)
    assert covtrack.ScenarioError is ScenarioError


@pytest.mark.parametrize("kwargs, starts", [
    ({"sweep_file": "velocty"}, "sweep_file: velocty: file not found; did you mean"),
    ({"workers": 0}, "workers: must be in [1, 256], got 0"),
    ({"workers": 2, "distributed": True}, "workers: --distributed runs one case at a time"),
    ({"seeds": "a-b"}, "seeds: expected seeds like 0,1,2 or 0-4, got 'a-b'"),
    ({"overrides": ["run.steps"]}, "overrides: expected KEY=VALUE, got 'run.steps'"),
])
def test_a_bad_sweep_argument_is_a_usage_error_naming_the_parameter(kwargs, starts, tmp_path):
    args = {"sweep_file": "velocity", **kwargs}
    with pytest.raises(covtrack.UsageError) as err:
        covtrack.sweep(args.pop("sweep_file"), out=tmp_path, **args)
    assert str(err.value).startswith(starts), str(err.value)
    assert list(tmp_path.iterdir()) == []


def test_scenarios_lists_the_names_simulate_and_sweep_take():
    names, sweeps = covtrack.scenarios(), covtrack.scenarios(sweeps=True)
    assert {"base", "importance", "out_of_range"} <= set(names) and "velocity" in sweeps
    assert names["base"].resolve() == BASE and sweeps["velocity"].name == "velocity.toml"


def test_view_of_a_run_without_a_recording_names_the_parameter(api_run):
    with pytest.raises(covtrack.UsageError, match=r"^run: .*: no Rerun recording"):
        covtrack.view(api_run)


@pytest.mark.parametrize("kwargs, says", [
    ({"ros2_range": "subnet"}, "ros2_range: only with --ros2 or ros2.robots"),
    ({"ros2_range": "wan"}, "ros2_range: expected one of None, 'localhost', 'subnet', got 'wan'"),
    ({"ros2": "yes"}, "ros2: expected one of True, False, got 'yes'"),
])
def test_a_bad_ros2_argument_is_a_usage_error_naming_the_parameter(kwargs, says, tmp_path):
    with pytest.raises(covtrack.UsageError) as exc:
        covtrack.simulate(BASE, {"run.steps": 2}, out=tmp_path, progress=False, **kwargs)
    assert str(exc.value).startswith(says)
    assert list(tmp_path.iterdir()) == []


def test_export_refuses_what_is_no_run_and_a_format_other_than_mcap(tmp_path):
    with pytest.raises(covtrack.UsageError, match=r"^run: .*: not a run directory"):
        covtrack.export(tmp_path)
    with pytest.raises(covtrack.UsageError, match=r"^mcap: True is the one format"):
        covtrack.export(tmp_path, mcap=False)
    assert list(tmp_path.iterdir()) == []
