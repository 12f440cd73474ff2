"""Tests for supervisor/study/sweep.py: a tiny real sweep (its run directories, figure, CSV and
limit JSON against the runs' metrics.csv), the settle/cover/limit definitions, bad sweep files,
and the five sweep files of scenarios/sweeps/ expanding to the paper's cases."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import pytest

from covtrack.common.scenario.schema import ScenarioError, load
from covtrack.supervisor.output.rundir import metric_columns, read_metrics
from covtrack.supervisor.study import sweep
from tests.support.sweeps import assert_refused, write_sweep

ROOT = Path(__file__).resolve().parents[1]
SWEEPS = ROOT / "scenarios" / "sweeps"
BASE = ROOT / "scenarios" / "base.toml"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"

TINY = f"""
[sweep]
name = "tiny"
base = "{BASE}"
steps = 6
metric = "sum_dist_to_center"
extra_metrics = ["cost_H"]
title = "tiny"
ylabel = "sum of distances to O [m]"
legend = "v = {{value:g}}"

[vary]
key = "targets.motion.velocity_m_per_step[0]"
values = [0.3, 0.5]

[limit]
start = 0.3
stop = 0.5
step = 0.2
window_steps = 2
name = "max_trackable_velocity"
"""


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("sweep")
    sw = sweep.load_sweep(write_sweep(tmp, TINY))
    summary = sweep.run_sweep(sw, tmp / "out", workers=2, progress=False)
    return sw, tmp / "out" / "tiny", summary


def _csv(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _settle_brute(series: list[float], tol: float) -> int:
    final = series[-1]
    return min(k for k in range(len(series))
               if all(abs(v - final) <= tol * abs(final) for v in series[k:]))


def test_tiny_sweep_one_run_per_case_and_a_real_figure(tiny):
    sw, out, summary = tiny
    assert sorted(p.name for p in out.iterdir() if p.is_dir()) == ["00_0p3", "01_0p5", "limit",
                                                                   "plots"]
    for case in ("00_0p3", "01_0p5"):
        assert len(read_metrics(out / case)) == 6
        assert json.loads((out / case / "summary.json").read_text())["outcome"] == "completed"
    for png in ("tiny.png", "tiny_cost_H.png"):
        data = (out / "plots" / png).read_bytes()
        assert data[:8] == PNG_MAGIC and len(data) > 5_000
    assert summary["figures"] == ["plots/tiny.png", "plots/tiny_cost_H.png",
                                  "plots/tiny_layouts.png"]
    assert not list(out.glob("*.png"))  # one place: plots/
    assert [c["outcome"] for c in summary["cases"]] == ["completed", "completed"]


def test_tiny_sweep_csv_agrees_with_the_runs(tiny):
    sw, out, _ = tiny
    rows = _csv(out / "tiny.csv")
    key = "targets.motion.velocity_m_per_step[0]"
    assert list(rows[0]) == [*sweep.COLUMNS, "final_connected", key, "replicate", "seed"]
    assert [float(r["value"]) for r in rows] == [0.3, 0.5]
    assert [r[key] for r in rows] == [r["value"] for r in rows]
    assert [(r["replicate"], r["seed"]) for r in rows] == [("", "0"), ("", "0")]
    for row in rows:
        metrics = read_metrics(Path(row["run_dir"]))
        last = metrics[-1]
        for col in ("cost_H", "sum_dist_to_center", "mean_dist_to_center", "targets_covered"):
            assert float(row[f"final_{col}"]) == pytest.approx(last[col], rel=1e-12)
        assert row["final_connected"] == ("true" if last["connected"] else "false")
        assert row["final_targets_covered"] == str(last["targets_covered"]) != "12"
        # after 6 steps some target is uncovered: never tracked, so no settle or cover time
        assert row["steps_to_settle"] == "" and row["steps_to_cover_all"] == ""
        assert int(row["n_targets"]) == 12
    # the slower formation is closer to the agents after 6 steps
    assert float(rows[0]["final_sum_dist_to_center"]) < float(rows[1]["final_sum_dist_to_center"])


def test_tiny_sweep_limit_grid_and_json(tiny):
    _, out, summary = tiny
    lrows = _csv(out / "limit.csv")
    assert [float(r["value"]) for r in lrows] == [0.3, 0.5]
    for r in lrows:
        covered = [m["targets_covered"] for m in read_metrics(Path(r["run_dir"]))]
        assert int(r["min_covered_in_window"]) == min(covered[-2:])
        assert int(r["trackable"]) == int(min(covered[-2:]) >= 12)
    # after 6 steps the agents have not reached the front targets yet: nothing is trackable
    assert summary["max_trackable_velocity"] is None
    assert summary["first_untrackable_value"] == 0.3
    assert json.loads((out / "sweep.json").read_text())["limit_grid"] == [0.3, 0.5]


def test_rerun_replaces_a_sweep_output_but_not_other_directories(tmp_path):
    out = tmp_path / "x"
    sweep._prepare(out)
    (out / "old").mkdir()
    sweep._prepare(out)
    assert not (out / "old").exists()
    other = tmp_path / "y"
    other.mkdir()
    (other / "keep.txt").write_text("mine")
    with pytest.raises(ScenarioError, match="not a sweep's output"):
        sweep._prepare(other)


def test_tiny_sweep_long_steps_table(tiny):
    sw, out, summary = tiny
    rows = _csv(out / "sweep_steps.csv")
    key = "targets.motion.velocity_m_per_step[0]"
    assert list(rows[0])[:4] == ["case", key, "replicate", "seed"]
    assert list(rows[0])[4:] == list(metric_columns("centralized"))  # no msgs_*: centralised
    assert [(r["case"], r["step"]) for r in rows] == [
        (c, str(k)) for c in ("00_0p3", "01_0p5") for k in range(6)]
    for r in rows:
        metrics = read_metrics(out / r["case"])[int(r["step"])]
        assert float(r["cost_H"]) == metrics["cost_H"] and float(r[key]) in (0.3, 0.5)
    assert summary["steps_table"] == "sweep_steps.csv" and summary["replicates"] is None


def test_settle_and_cover_definitions():
    assert sweep.steps_to_settle([10.0, 5.0, 4.0, 4.1, 3.99, 4.0]) == 2
    assert sweep.steps_to_settle([1.0, 2.0, 3.0]) is None  # still moving: not settled
    assert sweep.steps_to_settle([7.0, 7.0]) == 0
    for n in range(2, 8):  # against the definition, brute force
        series = [10.0 / (k + 1) for k in range(n)] + [1.0] * 3
        assert sweep.steps_to_settle(series) == _settle_brute(series, 0.05)
    assert sweep.steps_to_cover_all([0, 3, 12, 11, 12, 12], 12) == 4
    assert sweep.steps_to_cover_all([12, 12, 11], 12) is None
    rows = [{"value": v, "trackable": t} for v, t in ((0.3, 1), (0.2, 1), (0.4, 0), (0.5, 1))]
    assert sweep.max_trackable(rows) == (0.3, 0.4)
    assert sweep.max_trackable([{"value": 0.2, "trackable": 1}]) == (0.2, None)


def test_block_layout_reproduces_the_base_and_grows_around_it():
    base = load(BASE)
    assert [tuple(p) for p in sweep._near_base(base, 6)] == list(base.agents.positions)
    for n in (4, 8, 12, 16):
        pts = sweep._near_base(base, n)
        assert len(pts) == n == len({tuple(p) for p in pts})
        cx, cy = (sum(p[k] for p in pts) / n for k in (0, 1))
        assert math.hypot(cx + 7.75, cy) < 1.3  # near the base block's centre (-7.75, 0)
        assert min(math.dist(p, q) for i, p in enumerate(pts) for q in pts[i + 1:]) == 2.5


def _cases(name: str):
    sw = sweep.load_sweep(SWEEPS / f"{name}.toml")
    return sw, sweep.expand(sw)


def test_velocity_sweep_file():
    sw, cases = _cases("velocity")
    assert sw.steps == 60 and sw.metric == "sum_dist_to_center"
    assert [c.scenario.targets.motion.velocity_m_per_step for c in cases] == [
        (v, 0.0) for v in (0.25, 0.3, 0.35, 0.4, 0.45, 0.5)]
    grid = sweep.limit_values(sw.limit)
    assert len(grid) == 31 and grid[0] == 0.2 and grid[-1] == 0.5 and 0.3 in grid
    assert sw.limit.window_steps == 15 and sw.limit.name == "max_trackable_velocity"


def test_sensing_radius_sweep_file_links_r_to_2s():
    sw, cases = _cases("sensing_radius")
    assert sw.steps == 80
    pairs = [(c.scenario.agents.sensing_radius_m, c.scenario.agents.comm_radius_m) for c in cases]
    assert pairs == [(s, 2 * s) for s in (2.0, 2.5, 3.0, 3.5, 4.0)]


def test_comm_radius_sweep_file():
    sw, cases = _cases("comm_radius")
    assert {c.scenario.agents.sensing_radius_m for c in cases} == {2.5}
    assert [c.scenario.agents.comm_radius_m for c in cases] == [5.0, 6.0, 7.0, 8.0, 9.0, 10.0]


def test_agents_sweep_file():
    sw, cases = _cases("agents")
    assert sw.steps == 300 and sw.metric == "mean_dist_to_center"
    assert [c.scenario.n_agents for c in cases] == [4, 6, 8, 12, 16]
    assert cases[1].scenario.agents.positions == load(BASE).agents.positions


def test_method_sweep_file():
    sw, cases = _cases("method")
    assert sw.steps == 30
    assert [c.scenario.tracking.method for c in cases] == ["boundaries", "importance"]
    assert cases[1].scenario.tracking.area == (-12.0, 24.0, -8.0, 8.0)
    assert {c.scenario.run.steps for c in cases} == {30}


GOOD = {"sweep": f'name = "b"\nbase = "{BASE}"\nmetric = "sum_dist_to_center"',
        "vary": 'key = "agents.sensing_radius_m"\nvalues = [2.0, 3.0]'}


def _sweep_text(**tables: str) -> str:
    parts = {**GOOD, **tables}
    return "\n".join(f"[{k}]\n{v}" for k, v in parts.items() if v is not None)


BAD = [
    (_sweep_text(vary='values = [1.0]'), "vary.key: required key is missing"),
    (_sweep_text(sweep=GOOD["sweep"] + '\ncolour = "red"'), "sweep.colour: unknown key"),
    (_sweep_text(sweep=GOOD["sweep"].replace("sum_dist", "total_dist")), "sweep.metric"),
    (_sweep_text(sweep=GOOD["sweep"] + "\nsteps = 0"), "sweep.steps: must be >= 1"),
    (_sweep_text(sweep=GOOD["sweep"] + '\nsteps = "ten"'), "sweep.steps: expected an integer"),
    (_sweep_text(sweep=GOOD["sweep"].replace(str(BASE), "nope.toml")), "sweep.base"),
    (_sweep_text(sweep=GOOD["sweep"] + '\nlegend = "{val}"'), "sweep.legend"),
    (_sweep_text(vary='key = "agents.sensing_radius_m"\nvalues = []'), "vary.values"),
    (_sweep_text(vary='key = "agents.sensing_radius_m"\nvalues = [2.0, 2.0]'), "vary.values"),
    (_sweep_text(vary='key = "agents.count"\nvalues = [4, 5.5]'), "vary.values"),
    (_sweep_text(vary='key = "a b"\nvalues = [1.0]'), "vary.key"),
    (_sweep_text(vary=GOOD["vary"] + '\nlinked = [{key = "agents.comm_radius_m", scale = "x"}]'),
     "vary.linked[0].scale"),
    (_sweep_text(limit="start = 0.2\nstop = 0.5\nstep = 0.1\nwindow_steps = 99"),
     "limit.window_steps"),
    (_sweep_text(limit="start = 0.5\nstop = 0.2\nstep = 0.1\nwindow_steps = 5"), "limit.stop"),
    (_sweep_text(limit="start = 0.2\nstop = 0.5\nwindow_steps = 5"), "limit.step"),
    (_sweep_text(extra="x = 1"), "extra: unknown key (value {'x': 1}); the keys are sweep, vary, "
                                 "limit"),
    (_sweep_text(sweep=None), "sweep.name: required key is missing"),
    (_sweep_text(vary='key = "agents.sensing_radius_m"\nvalues = [true]'),
     "vary.values[0]: expected an integer, a number or a string, got True"),
    (_sweep_text(vary=GOOD["vary"] + "\nlinked = [3]"), "vary.linked[0]: expected a table, got 3"),
    (_sweep_text(limit="start = 0.2\nstop = nan\nstep = 0.1\nwindow_steps = 5"),
     "limit.stop: must be a finite number, got nan"),
    ("[sweep\nname = 1", "not valid TOML"),
]


@pytest.mark.parametrize(("text", "message"), BAD, ids=[m for _, m in BAD])
def test_bad_sweep_file_names_the_key(tmp_path, text, message):
    assert_refused(tmp_path, text, message)


@pytest.mark.parametrize(("vary", "message"), [
    ('key = "agents.sensign_radius_m"\nvalues = [2.0]', "agents.sensign_radius_m: unknown key"),
    ('key = "agents.sensing_radius_m"\nvalues = [-1.0]', "agents.sensing_radius_m: must be > 0"),
    ('key = "targets.motion.velocity_m_per_step[5]"\nvalues = [0.3]', "vary.key"),
])
def test_bad_case_names_the_sweep_file_and_the_key(tmp_path, vary, message):
    path = write_sweep(tmp_path, _sweep_text(vary=vary))
    with pytest.raises(ScenarioError) as err:
        sweep.expand(sweep.load_sweep(path))
    assert message in str(err.value) and str(path) in str(err.value)


def test_main_reports_a_bad_file_with_status_2(tmp_path, capsys):
    path = write_sweep(tmp_path, _sweep_text(vary='values = [1.0]'))
    assert sweep.main([str(path), "--out", str(tmp_path / "out")]) == 2
    assert "vary.key: required key is missing" in capsys.readouterr().err


def test_command_line_set_reaches_every_case_and_the_title(tmp_path):
    path = write_sweep(tmp_path, _sweep_text())
    sw = sweep.load_sweep(path, steps=7, sets=("targets.formation.spacing_m=3.0",))
    cases = sweep.expand(sw)
    assert {c.scenario.targets.formation.spacing_m for c in cases} == {3.0}
    assert {c.scenario.run.steps for c in cases} == {7}
    assert sw.title.endswith("--set targets.formation.spacing_m=3.0")
    with pytest.raises(ScenarioError, match="targets.formation.spacing_m"):
        sweep.expand(sweep.load_sweep(path, sets=("targets.formation.spacing_m=-1.0",)))


@pytest.mark.integration
def test_distributed_case_matches_the_centralised_one(tmp_path, tiny):
    """--distributed: the case runs as real processes over Zenoh and gives the same numbers."""
    _, out, _ = tiny
    text = TINY.split("[limit]")[0].replace("values = [0.3, 0.5]", "values = [0.3]")
    sw = sweep.load_sweep(write_sweep(tmp_path, text))
    summary = sweep.run_sweep(sw, tmp_path / "out", distributed=True, progress=False)
    assert summary["mode"] == "distributed" and summary["cases"][0]["outcome"] == "completed"
    dist = _csv(tmp_path / "out" / "tiny" / "tiny.csv")[0]
    cent = _csv(out / "tiny.csv")[0]
    for col in ("final_cost_H", "final_sum_dist_to_center", "final_targets_covered"):
        assert float(dist[col]) == pytest.approx(float(cent[col]), rel=1e-9)


def test_add_parser_wires_the_sweep_subcommand():
    import argparse

    parser = argparse.ArgumentParser(prog="covtrack")
    sweep.add_parser(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["sweep", "v.toml", "--workers", "3", "--distributed", "--steps",
                              "9", "--set", "agents.sensing_radius_m=2.0", "--no-limit"])
    assert (args.command, args.sweep_file, args.workers, args.distributed, args.steps) == (
        "sweep", "v.toml", 3, True, 9)
    assert args.overrides == ["agents.sensing_radius_m=2.0"] and args.no_limit
    assert args.out == "runs/sweeps" and not args.no_progress


def test_covtrack_plot_remakes_a_sweeps_figures_in_its_plots_folder(tiny):
    from covtrack.supervisor.output.figures_cli import replot

    sw, out, summary = tiny
    before = {name: (out / name).read_bytes() for name in summary["figures"]}
    for name in summary["figures"]:
        (out / name).unlink()
    written = replot(out, "png,svg")  # the paper style, as the sweep drew them: the same files
    assert written == [out / name.replace(".png", ext) for name in summary["figures"]
                       for ext in (".png", ".svg")]
    for name in summary["figures"]:
        assert (out / name).read_bytes() == before[name]
        svg = (out / name).with_suffix(".svg")
        assert svg.read_text().lstrip().startswith("<?xml")
    assert sorted(p.name for p in out.iterdir() if p.suffix in (".png", ".svg")) == []


def test_covtrack_plot_names_a_sweep_whose_file_is_gone(tiny, tmp_path):
    import shutil

    from covtrack.supervisor.output.figures_cli import replot

    _, out, _ = tiny
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    meta = json.loads((copy / "sweep.json").read_text())
    meta["source"] = str(tmp_path / "gone.toml")
    (copy / "sweep.json").write_text(json.dumps(meta))
    with pytest.raises(ScenarioError, match="gone.toml.*is gone"):
        replot(copy)
