"""Sweeps over several keys (a product grid) and over seeds (replicates): the cases, the tables
(a column per varied key, replicate, seed; the long per-step table), the mean ± sd bands of the
figures, and the sweep-file errors of the new tables."""

from __future__ import annotations

import csv
import math
import statistics
from pathlib import Path

import pytest
from matplotlib.collections import PolyCollection

from covtrack.supervisor.output import sweep_figures
from covtrack.supervisor.output.figure_series import sweep_figure
from covtrack.supervisor.output.figure_style import paper_style
from covtrack.supervisor.output.rundir import read_metrics
from covtrack.supervisor.study import sweep, sweep_outputs
from tests.support.sweeps import assert_refused, write_sweep

ROOT = Path(__file__).resolve().parents[1]
BASE = ROOT / "scenarios" / "base.toml"

GRID = f"""
[sweep]
name = "grid"
base = "{BASE}"
steps = 4
metric = "sum_dist_to_center"
set = ["agents.noise_std_m=0.2"]

[[vary]]
key = "targets.motion.velocity_m_per_step[0]"
values = [0.2, 0.4]
legend = "v = {{value:g}}"

[[vary]]
key = "agents.sensing_radius_m"
values = [2.5, 3.0]

[replicates]
seeds = [5, 6, 7]
"""


def _csv(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def grid(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("grid")
    sw = sweep.load_sweep(write_sweep(tmp, GRID))
    summary = sweep.run_sweep(sw, tmp / "out", workers=2, progress=False)
    return sw, tmp / "out" / "grid", summary


def test_the_grid_is_the_product_of_the_keys_times_the_seeds(grid):
    sw, _, _ = grid
    cases = sweep.expand(sw)
    assert len(cases) == 2 * 2 * 3
    assert [(c.values, c.seed) for c in cases[:4]] == [
        ((0.2, 2.5), 5), ((0.2, 2.5), 6), ((0.2, 2.5), 7), ((0.2, 3.0), 5)]
    assert [c.point for c in cases] == [p for p in range(4) for _ in range(3)]
    c = cases[4]  # v = 0.2, s = 3.0, seed 6
    assert c.slug == "01_0p2_3_seed6" and c.label == "v = 0.2, sensing_radius_m = 3.0"
    assert c.scenario.run.seed == 6 and c.scenario.agents.sensing_radius_m == 3.0
    assert c.scenario.targets.motion.velocity_m_per_step == (0.2, 0.0)
    assert c.overrides[-1] == "run.seed=6" and c.scenario.agents.noise_std_m == 0.2


def test_the_case_table_names_each_key_the_replicate_and_the_seed(grid):
    sw, out, summary = grid
    rows = _csv(out / "grid.csv")
    keys = ["targets.motion.velocity_m_per_step[0]", "agents.sensing_radius_m"]
    assert list(rows[0]) == [*sweep.COLUMNS, "final_connected", *keys, "replicate", "seed"]
    assert [(r[keys[0]], r[keys[1]], r["replicate"], r["seed"]) for r in rows[:4]] == [
        ("0.2", "2.5", "0", "5"), ("0.2", "2.5", "1", "6"), ("0.2", "2.5", "2", "7"),
        ("0.2", "3.0", "0", "5")]
    assert rows[0]["value"] == "0.2, 2.5"
    assert {r["outcome"] for r in rows} == {"completed"}
    # the noise is seeded: replicates of one point differ, a point's seed repeats nothing
    finals = [float(r["final_sum_dist_to_center"]) for r in rows[:3]]
    assert len(set(finals)) == 3
    assert summary["replicates"] == {"seeds": [5, 6, 7], "keys": ["run.seed"]}
    assert summary["keys"] == keys and summary["cases"][4]["seed"] == 6


def test_the_steps_table_holds_every_case_and_step(grid):
    sw, out, _ = grid
    rows = _csv(out / "sweep_steps.csv")
    assert len(rows) == 12 * 4
    first = rows[4]  # the second case, step 0
    assert (first["case"], first["step"], first["seed"], first["replicate"]) == (
        "00_0p2_2p5_seed6", "0", "6", "1")
    again = read_metrics(out / first["case"])[0]
    assert float(first["cost_H"]) == again["cost_H"] and first["connected"] in ("true", "false")


def test_the_figure_draws_the_mean_and_a_band_of_one_sd_per_point(grid):
    sw, out, _ = grid
    cases = sweep.expand(sw)
    args = sweep_outputs.curves(sw, cases, out, "sum_dist_to_center")
    label = cases[0].label
    runs = [[r["sum_dist_to_center"] for r in read_metrics(out / c.slug)] for c in cases[:3]]
    for k in range(4):
        values = [run[k] for run in runs]
        assert args["series"][label][k] == pytest.approx(statistics.mean(values), rel=1e-12)
        assert args["spread"][label][k] == pytest.approx(statistics.stdev(values), rel=1e-9,
                                                         abs=1e-12)
    assert list(args["styles"].values()) == ["-", "--", "-", "--"]
    assert args["values"] == [0.2, 0.2, 0.4, 0.4]
    assert list(args["panels"].values()) == [
        ("sensing_radius_m = 2.5", "v = 0.2"), ("sensing_radius_m = 3.0", "v = 0.2"),
        ("sensing_radius_m = 2.5", "v = 0.4"), ("sensing_radius_m = 3.0", "v = 0.4")]
    with paper_style():
        fig = sweep_figure(ylabel="d", title="t", **args)
    panels = [ax for ax in fig.axes if ax.axison]  # one per value of the second key
    assert [ax.get_title() for ax in panels] == ["sensing_radius_m = 2.5", "sensing_radius_m = 3.0"]
    bands = [[c for c in ax.collections if isinstance(c, PolyCollection)] for ax in panels]
    assert [len(b) for b in bands] == [2, 2]  # one band per grid point, in its panel
    assert [t.get_text() for t in fig.legends[0].get_texts()] == ["v = 0.2", "v = 0.4"]
    assert fig.get_suptitle() == "t" and panels[0].get_ylabel() == "d"
    assert (out / "plots" / "grid.png").stat().st_size > 5000


def test_a_two_key_grid_lays_its_final_layouts_out_as_the_grid(grid, monkeypatch):
    sw, out, _ = grid
    shapes = []
    real = sweep_figures.sweep_layouts_figure
    monkeypatch.setattr(sweep_figures, "sweep_layouts_figure",
                        lambda cases, title=None, shape=None, **kw: shapes.append(shape) or
                        real(cases, title, shape, **kw))
    sweep_outputs.figures(sw, out, sweep.expand(sw))
    assert shapes == [(2, 2)]  # rows: the first key's values, columns: the second's


def test_mean_sd_of_ragged_runs():
    mean, sd = sweep_outputs._mean_sd([[1.0, 2.0, 3.0], [3.0, 4.0]])
    assert mean == [2.0, 3.0, 3.0]
    assert sd[:2] == pytest.approx([math.sqrt(2), math.sqrt(2)]) and math.isnan(sd[2])


def test_fault_seed_replicates_and_the_seeds_flag(tmp_path):
    text = GRID.replace('seeds = [5, 6, 7]', 'seeds = [1, 2]\nkeys = ["run.seed", "faults.seed"]')
    sw = sweep.load_sweep(write_sweep(tmp_path, text), seeds=(3, 4, 8))
    assert sw.seeds == (3, 4, 8) and sw.seed_keys == ("run.seed", "faults.seed")
    case = sweep.expand(sw)[2]
    assert (case.scenario.run.seed, case.scenario.faults.seed) == (8, 8)
    assert sweep._seeds("0-3") == (0, 1, 2, 3) and sweep._seeds("5,-2") == (5, -2)


def test_an_old_single_key_file_has_no_replicates(tmp_path):
    sw = sweep.load_sweep(ROOT / "scenarios" / "sweeps" / "sensing_radius.toml")
    assert sw.seeds == () and sw.keys == ("agents.sensing_radius_m",)
    assert [c.slug for c in sweep.expand(sw)][:2] == ["00_2", "01_2p5"]
    assert {c.replicate for c in sweep.expand(sw)} == {None}


BAD = [
    (GRID + '\n[limit]\nstart = 0.2\nstop = 0.4\nstep = 0.1\nwindow_steps = 2\n',
     "limit: needs a single [vary] table, got 2"),
    (GRID.replace("seeds = [5, 6, 7]", "seeds = [5, 5]"), "replicates.seeds: seeds repeat"),
    (GRID.replace("seeds = [5, 6, 7]", "seeds = []"), "replicates.seeds: expected at least one"),
    (GRID.replace("seeds = [5, 6, 7]", 'seeds = [1]\nkeys = ["agents.count"]'),
     "replicates.keys: expected some of run.seed, faults.seed"),
    (GRID.replace("seeds = [5, 6, 7]", "seeds = [1.5]"), "replicates.seeds[0]: expected an int"),
    (GRID.replace('key = "agents.sensing_radius_m"',
                  'key = "targets.motion.velocity_m_per_step[0]"'), "vary[1].key: "),
    (GRID.replace('values = [2.5, 3.0]', "values = []"), "vary[1].values: expected at least"),
    (GRID.replace('legend = "v = {value:g}"', 'legend = "{val}"'), "vary[0].legend"),
    (GRID.replace('metric = "sum_dist_to_center"', 'metric = "sum_dist_to_centre"'),
     "did you mean sum_dist_to_center?"),
    (GRID.replace('seeds = [5, 6, 7]', 'seeds = [1]\ncolour = 3'),
     "replicates.colour: unknown key"),
]


@pytest.mark.parametrize(("text", "message"), BAD, ids=[m for _, m in BAD])
def test_bad_grid_or_replicates_names_the_key(tmp_path, text, message):
    assert_refused(tmp_path, text, message)
