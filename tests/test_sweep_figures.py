"""A sweep's figures: final layouts side by side, sequential colours for ordered values."""

from __future__ import annotations

import json

import matplotlib
import pytest

from covtrack.supervisor.output.figure_style import UNCOVERED_GID, sweep_colors
from covtrack.supervisor.output.sweep_figures import plot_sweep_layouts, sweep_layouts_figure

PARAMS = {"sensing_radius_m": 3.0, "comm_radius_m": 6.0, "method": "boundaries", "area": None,
          "density_sigma2": 0.5, "n_agents": 2, "n_targets": 2}


def case_dir(tmp_path, name: str, target_x: float):
    """A run directory of two steps: agents at (0, 0), (1, 0); targets at (0, 1), (x, 0)."""
    run = tmp_path / name
    run.mkdir()
    lines = []
    for k in range(2):
        agents = [{"id": i, "pos": [float(i), 0.0], "centroid": [float(i), 0.0], "cell": [],
                   "goal": [float(i), 0.0]} for i in (0, 1)]
        targets = [{"id": 0, "pos": [0.0, 1.0]}, {"id": 1, "pos": [target_x, 0.0]}]
        lines.append(json.dumps({"step": k, "agents": agents, "targets": targets,
                                 "rect": [-1.0, target_x, -1.0, 1.0], "mst_edges": [[0, 1]]}))
    (run / "steps.jsonl").write_text("\n".join(lines) + "\n")
    (run / "summary.json").write_text(json.dumps({"params": PARAMS}))
    return run


def test_one_panel_per_case_with_shared_limits_and_coverage_titles(tmp_path):
    cases = [("near", case_dir(tmp_path, "a", 3.5)), ("far", case_dir(tmp_path, "b", 12.0)),
             ("farther", case_dir(tmp_path, "c", 14.0))]
    fig = sweep_layouts_figure(cases, "targets' x")
    panels = [ax for ax in fig.axes if ax.axison]
    assert [ax.get_title() for ax in panels] == [
        "near\n2 of 2 covered", "far\n1 of 2 covered", "farther\n1 of 2 covered"]
    assert len({ax.get_xlim() for ax in panels}) == 1 and len({ax.get_ylim() for ax in panels}) == 1
    marked = [[ln for ln in ax.lines if ln.get_gid() == UNCOVERED_GID] for ax in panels]
    assert [len(m) for m in marked] == [0, 1, 1]
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert "uncovered targets" in labels and "sensing disks" in labels
    assert fig.get_suptitle() == "targets' x"
    out = plot_sweep_layouts(tmp_path / "out" / "layouts.png", cases, formats=("pdf",))
    assert [p.name for p in out] == ["layouts.png", "layouts.pdf"]


@pytest.mark.parametrize("n, shape", [(2, (1, 2)), (3, (1, 3)), (4, (2, 2)), (5, (2, 3)),
                                      (7, (3, 3)), (8, (3, 3))])
def test_the_panels_fill_their_rows_evenly(tmp_path, n, shape):
    cases = [(f"case {k}", case_dir(tmp_path, f"c{k}", 3.5)) for k in range(n)]  # a tall view
    fig = sweep_layouts_figure(cases)
    rows, cols = fig.axes[0].get_subplotspec().get_gridspec().get_geometry()
    assert (rows, cols) == shape
    assert sum(ax.axison for ax in fig.axes) == n  # the unused slots are hidden


def test_sweep_curves_keep_their_legend_off_the_axes():
    from covtrack.supervisor.output.figure_series import sweep_figure

    series = {f"v = {v}": [10.0 - k * v for k in range(5)] for v in (0.25, 0.5)}
    fig = sweep_figure(series, "sum d [m]", "t", values=[0.25, 0.5],
                       spread={"v = 0.25": [0.5] * 5})
    (ax,) = fig.axes
    assert ax.get_legend() is None and len(fig.legends) == 1
    assert [t.get_text() for t in fig.legends[0].get_texts()] == list(series)
    fig.draw_without_rendering()  # the constrained layout places the legend
    legend_box = fig.legends[0].get_window_extent()
    assert legend_box.x0 >= ax.get_window_extent().x1  # beside the axes, not over them


def test_sweep_layouts_need_a_case(tmp_path):
    with pytest.raises(ValueError, match="no sweep case"):
        sweep_layouts_figure([])


def test_ordered_values_get_a_sequential_colormap_by_rank():
    viridis = matplotlib.colormaps["viridis"]
    assert sweep_colors([4, 16, 8]) == [viridis(0.05), viridis(0.85), viridis(0.45)]
    assert sweep_colors(["boundaries", "importance"]) == ["C0", "C1"]
    assert sweep_colors([2.5]) == ["C0"]


# --- covtrack.figures on real sweeps: curves, layouts, identical replicates ---

SEEDED = """
[sweep]
name = "{name}"
base = "{base}"
steps = 4
metric = "sum_dist_to_center"
title = "tiny"
ylabel = "sum of distances to O [m]"
legend = "v = {{value:g}}"
set = [{sets}]

[vary]
key = "targets.motion.velocity_m_per_step[0]"
values = [0.3, 0.5]

[replicates]
seeds = [0, 1]
"""


@pytest.fixture(scope="module")
def seeded(tmp_path_factory):
    """Two tiny sweeps with two seeds each: the base scenario (no randomness: the seeds give
    identical runs) and the same with localisation noise (the seeds differ)."""
    from pathlib import Path

    from covtrack.supervisor.study import sweep
    from tests.support.sweeps import write_sweep

    base = Path(__file__).resolve().parents[1] / "scenarios" / "base.toml"
    tmp = tmp_path_factory.mktemp("seeded")
    out = {}
    for name, sets in (("plain", ""), ("noisy", '"agents.noise_std_m=0.2"')):
        sw = sweep.load_sweep(write_sweep(tmp, SEEDED.format(name=name, base=base, sets=sets),
                                          f"{name}.toml"))
        sweep.run_sweep(sw, tmp / "out", workers=1, progress=False)
        out[name] = tmp / "out" / name
    return out


def test_identical_replicates_are_named_so_and_drawn_without_a_band(seeded):
    from matplotlib.collections import PolyCollection

    from covtrack import figures

    plain = figures.sweep_figure(seeded["plain"])
    (ax,) = plain.axes
    assert plain.legends[0].get_title().get_text() == "identical replicates (2 seeds of run.seed)"
    assert not [c for c in ax.collections if isinstance(c, PolyCollection)]
    assert [ln.get_label() for ln in ax.lines] == ["v = 0.3", "v = 0.5"]
    assert ax.get_title() == "" and plain.get_suptitle() == ""
    noisy = figures.sweep_figure(seeded["noisy"], style="report")
    (ax,) = noisy.axes
    assert ax.get_title() == "tiny\nmean ± sd over 2 seeds of run.seed"
    assert len([c for c in ax.collections if isinstance(c, PolyCollection)]) == 2  # the bands
    report = figures.sweep_figure(seeded["plain"], style="report")
    assert report.axes[0].get_title() == "tiny\nidentical replicates (2 seeds of run.seed)"
    cost = figures.sweep_figure(seeded["plain"], metric="cost_H")
    assert cost.axes[0].get_ylabel() == "cost H [m⁴]"
    with pytest.raises(ValueError, match="metric: 'nope' is not a metrics.csv column"):
        figures.sweep_figure(seeded["plain"], metric="nope")


def test_the_sweeps_own_figures_say_it_too(seeded):
    import json

    meta = json.loads((seeded["plain"] / "sweep.json").read_text())
    assert meta["figures"] == ["plots/plain.png", "plots/plain_layouts.png"]
    svg_dir = seeded["plain"]
    from covtrack.supervisor.output.figures_cli import replot

    written = replot(svg_dir, "svg")
    assert [p.name for p in written] == ["plain.png", "plain.svg", "plain_layouts.png",
                                         "plain_layouts.svg"]
    assert "identical replicates" in (svg_dir / "plots" / "plain.svg").read_text()
    noisy = replot(seeded["noisy"], "svg")
    assert "mean ± sd over 2 seeds" in noisy[1].read_text()


def test_sweep_layouts_figure_one_panel_per_grid_point(seeded):
    from matplotlib.figure import Figure

    from covtrack import figures

    fig = figures.sweep_layouts_figure(seeded["plain"])
    panels = [ax for ax in fig.axes if ax.axison]
    assert [ax.get_title().splitlines()[0] for ax in panels] == ["v = 0.3 (seed 0)",
                                                                 "v = 0.5 (seed 0)"]
    assert fig.get_suptitle() == "" and fig.get_size_inches()[0] == pytest.approx(3.5)
    assert figures.sweep_layouts_figure(seeded["plain"], style="report").get_suptitle() == "tiny"
    mine = Figure()
    axes = mine.subplots(1, 2)
    assert figures.sweep_layouts_figure(seeded["plain"], axes=axes) is mine
    assert axes[0].get_legend() is not None
    with pytest.raises(ValueError, match="not a sweep's folder"):
        figures.sweep_layouts_figure(seeded["plain"] / "00_0p3_seed0")
