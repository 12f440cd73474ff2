"""The paper-style figures are written as real, non-trivial PNGs."""

from __future__ import annotations

import math
import subprocess
import sys
import tomllib
from pathlib import Path

import matplotlib.image as mpimg
import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.ticker import MaxNLocator

from covtrack.common.metrics import View, targets_covered
from covtrack.common.scenario import schema as scn
from covtrack.supervisor.output.figure_series import (
    diagnostics_figure,
    metrics_figure,
)
from covtrack.supervisor.output.figure_style import (
    MARGIN,
    TARGET_GRAY,
    TREE_GRAY,
    UNCOVERED_GID,
    paper_style,
    parse_formats,
)
from covtrack.supervisor.output.figure_titles import headline, run_title
from covtrack.supervisor.output.plots import (
    layout_figure,
    plot_layout,
    plot_sweep,
    trajectories_figure,
    trajectory_points,
    write_plots,
)

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
PARAMS = {
    "sensing_radius_m": 3.0,
    "comm_radius_m": 6.0,
    "method": "boundaries",
    "area": None,
    "density_sigma2": 0.5,
}


def synthetic_run(n_steps: int = 20, n_agents: int = 6, n_targets: int = 12) -> list[dict]:
    """Agents closing in on a 3x4 target formation that drifts 0.3 m/step; disk-shaped cells."""
    theta = np.linspace(0, 2 * math.pi, 24, endpoint=False)
    records = []
    for k in range(n_steps):
        shift = 0.3 * k
        agents = []
        for i in range(n_agents):
            x = shift + 2.0 * (i % 3) + 6.0 / (1 + k)
            y = 3.0 * (i // 3) - 4.0 / (1 + k)
            cell = np.column_stack([x + 2.5 * np.cos(theta), y + 2.5 * np.sin(theta)])
            agents.append(
                {
                    "id": i,
                    "pos": [x, y],
                    "centroid": [x + 0.2, y + 0.1],
                    "goal": [x + 0.1, y],
                    "voronoi": [],
                    "mst": [],
                    "boundary": False,
                    "cell": cell.tolist(),
                }
            )
        targets = [
            {"id": j, "pos": [shift + 1.5 * (j % 4), 1.5 * (j // 4)]} for j in range(n_targets)
        ]
        records.append(
            {
                "step": k,
                "agents": agents,
                "targets": targets,
                "rect": [shift - 1, shift + 8, -3, 6],
                "mst_edges": [[i, i + 1] for i in range(n_agents - 1)],
            }
        )
    return records


def metric_rows(n_steps: int) -> list[dict]:
    # strings, as read back from metrics.csv, must work as well as numbers
    return [
        {
            "step": str(k),
            "cost_H": str(100 / (1 + k)),
            "sum_dist_to_center": 30 - k,
            "mean_dist_to_center": (30 - k) / 6,
            "targets_covered": min(12, k),
            "mst_length": 12.0 + math.sin(k),
            "min_agent_spacing": 2.0,
            "msgs_beacon": 30,
        }
        for k in range(n_steps)
    ]


def assert_real_png(path, min_bytes: int = 5_000) -> None:
    data = path.read_bytes()
    assert data[:8] == PNG_MAGIC, path
    assert len(data) > min_bytes, (path, len(data))
    pixels = mpimg.imread(path)
    assert pixels.ndim == 3 and pixels.shape[0] > 200 and pixels.shape[1] > 200
    assert float(pixels[..., :3].var()) > 1e-3, f"{path} is (nearly) a single colour"


@pytest.mark.parametrize("method", ["boundaries", "importance"])
def test_write_plots_makes_four_real_pngs(tmp_path, method):
    records = synthetic_run()
    paths = write_plots(tmp_path, records, metric_rows(len(records)), dict(PARAMS, method=method))
    names = ["final_layout.png", "trajectories.png", "metrics.png", "diagnostics.png"]
    assert paths == [tmp_path / "plots" / n for n in names]
    for p in paths:
        assert_real_png(p)


def test_final_layout_shows_the_paper_colours(tmp_path):
    path = write_plots(tmp_path, synthetic_run(), [], PARAMS)[0]
    rgb = (mpimg.imread(path)[..., :3] * 255).round().astype(int)

    def count(color, tol=40):
        return int((np.abs(rgb - np.asarray(color)).max(axis=-1) < tol).sum())

    assert count((215, 30, 30)) > 100  # red agents
    assert count((0, 170, 0)) > 100  # green fictitious rectangle
    assert count((30, 80, 220)) > 100  # blue coverage regions


def test_importance_levels_stay_light_enough_to_show_the_targets_and_the_tree():
    """φ's darkest level was near black under gray targets and gray tree links (invisible)."""
    rec = synthetic_run(n_steps=1)[0]
    fig = layout_figure(rec, dict(PARAMS, method="importance", density_sigma2=0.25))
    ax = fig.axes[0]
    (levels,) = [c for c in ax.collections if hasattr(c, "levels")]
    darkest = levels.cmap(levels.norm(levels.levels[-1]))
    assert min(darkest[:3]) > 0.3  # a mid gray at most (rgb in 0..1; black is 0)
    tree = [ln for ln in ax.lines if ln.get_color() == TREE_GRAY]
    assert tree and all(ln.get_path_effects() for ln in tree)  # edged in white
    targets = [ln for ln in ax.lines if ln.get_color() == TARGET_GRAY]
    assert targets and all(ln.get_markeredgecolor() == "white" for ln in targets)


def test_static_area_without_targets_or_metrics(tmp_path):
    records = synthetic_run(n_steps=3, n_targets=0)
    for rec in records:
        rec["rect"] = None
    params = dict(PARAMS, method="static", area=[-2.0, 12.0, -6.0, 6.0])
    layout, trajectories, metrics, diagnostics = write_plots(tmp_path, records, [], params)
    assert_real_png(layout)
    assert_real_png(trajectories)
    assert metrics.read_bytes()[:8] == PNG_MAGIC  # empty panels: "not recorded"
    assert diagnostics.read_bytes()[:8] == PNG_MAGIC  # a placeholder: "no metrics recorded"


def test_write_plots_refuses_an_empty_run(tmp_path):
    with pytest.raises(ValueError, match="no steps"):
        write_plots(tmp_path, [], [], PARAMS)


def test_plot_sweep(tmp_path):
    series = {
        f"{v} m/step": [20 + 10 * v * math.log1p(k) for k in range(60)]
        for v in (0.25, 0.3, 0.4, 0.5)
    }
    out = plot_sweep(
        tmp_path / "sweep" / "velocity.png", series, "sum of distances [m]", "formation velocity"
    )
    assert out == [tmp_path / "sweep" / "velocity.png"]
    assert_real_png(out[0])


# --- paper-ready figures: titles, uncovered targets, units, integer ticks, limits, formats ---

REPO = Path(__file__).resolve().parents[1]
BASE = REPO / "scenarios" / "base.toml"
BASE_PARAMS = dict(PARAMS, n_agents=6, n_targets=12, sensing_reduced=False,
                   sensing_radius_requested_m=3.0)


def run_dir_from(tmp_path, overrides: list[str]) -> Path:
    """A directory holding only the scenario.toml a run of base.toml with ``overrides`` writes."""
    (tmp_path / "scenario.toml").write_text(scn.dumps(scn.load(BASE, overrides)))
    return tmp_path


def test_title_names_the_scenario_its_parameters_and_the_changed_keys(tmp_path):
    run = run_dir_from(tmp_path, ["run.steps=5", "agents.sensing_radius_m=2.5"])
    params = dict(BASE_PARAMS, sensing_radius_m=2.5)
    title = run_title(run, params)
    assert title.splitlines() == [
        "base: boundaries, N = 6 agents, 12 targets, s = 2.5 m, r = 6 m",
        "changed from base.toml: agents.sensing_radius_m = 2.5, run.steps = 5",
    ]
    fig = layout_figure(synthetic_run(n_steps=2)[-1], params, title)
    assert (fig.get_suptitle(), fig.axes[0].get_title()) == (title, "final layout, step 1")
    traj = trajectories_figure(synthetic_run(n_steps=3), params, title)
    assert (traj.get_suptitle(), traj.axes[0].get_title()) == (title, "trajectories, steps 0-2")
    assert metrics_figure(metric_rows(3), params, title).get_suptitle() == title


def test_a_long_title_is_wrapped_and_clear_of_the_legend_and_the_page_edge(tmp_path):
    """A sweep case's title (a long name, three changed keys) ran into the legend on the right."""
    run = run_dir_from(tmp_path, ["run.name='velocity-02_0p35_seed1'", "run.seed=1",
                                  "agents.noise_std_m=0.1",
                                  "targets.motion.velocity_m_per_step=[0.35, 0.0]"])
    title = run_title(run, BASE_PARAMS)
    assert title.splitlines() == [
        "velocity-02_0p35_seed1:", "boundaries, N = 6 agents, 12 targets, s = 3 m, r = 6 m",
        "changed from base.toml: agents.noise_std_m = 0.1, run.seed = 1,",
        "targets.motion.velocity_m_per_step = [0.35, 0]"]  # broken after commas, <= 76 chars
    assert metrics_figure(metric_rows(3), BASE_PARAMS, title).get_suptitle() == title
    tall = synthetic_run(n_steps=2)[-1]  # a legend on the right
    wide = dict(tall, targets=[{"id": 0, "pos": [30.0, 0.0]}])  # a legend below
    with paper_style():  # as plot_layout and plot_trajectories draw them
        figs = [layout_figure(tall, BASE_PARAMS, title), layout_figure(wide, BASE_PARAMS, title),
                trajectories_figure(synthetic_run(n_steps=3), BASE_PARAMS, title)]
        for fig in figs:
            fig.draw_without_rendering()
    for fig in figs:
        text = fig._suptitle.get_window_extent()
        assert fig.bbox.x0 <= text.x0 and text.x1 <= fig.bbox.x1, (text, fig.bbox)
        assert not text.overlaps(fig.legends[0].get_window_extent())
        assert not text.overlaps(fig.axes[0].title.get_window_extent())


def test_title_without_changes_unknown_base_or_reduced_s(tmp_path):
    assert run_title(run_dir_from(tmp_path, []), BASE_PARAMS).splitlines()[1] == "as in base.toml"
    (tmp_path / "scenario.toml").write_text(scn.dumps(scn.from_dict(tomllib.loads(
        BASE.read_text()))))  # source "<memory>": no base file to compare with
    assert run_title(tmp_path, BASE_PARAMS) == (
        "base: boundaries, N = 6 agents, 12 targets, s = 3 m, r = 6 m")
    reduced = dict(BASE_PARAMS, sensing_radius_m=2.5, comm_radius_m=5.0, sensing_reduced=True)
    assert headline("x", reduced) == (
        "x: boundaries, N = 6 agents, 12 targets, s = 2.5 m (r/2; 3 m asked), r = 5 m")


def three_targets_record(far: bool) -> dict:
    """Two agents 1 m apart; targets at 0.5 m and 2.9 m from agent 0 and at (20, 0) or (4, 0)."""
    agents = [{"id": i, "pos": [float(i), 0.0], "centroid": [float(i), 0.1], "cell": [],
               "goal": [float(i), 0.0]} for i in (0, 1)]
    targets = [{"id": 0, "pos": [0.5, 0.0]}, {"id": 1, "pos": [0.0, 2.9]},
               {"id": 2, "pos": [20.0 if far else 4.0, 0.0]}]
    return {"step": 7, "agents": agents, "targets": targets, "rect": None, "mst_edges": [[0, 1]]}


def uncovered_lines(fig) -> list:
    return [ln for ln in fig.axes[0].lines if ln.get_gid() == UNCOVERED_GID]


@pytest.mark.parametrize("maker", ["layout", "trajectories"])
def test_uncovered_targets_are_marked_exactly_when_some_target_is_uncovered(maker):
    def figure(rec):
        if maker == "layout":
            return layout_figure(rec, PARAMS)
        return trajectories_figure([dict(rec, step=6), rec], PARAMS)

    far, near = three_targets_record(True), three_targets_record(False)
    view = View({0: (0.0, 0.0), 1: (1.0, 0.0)}, [tuple(t["pos"]) for t in far["targets"]],
                None, 3.0, 6.0, "boundaries", 0.5)
    assert targets_covered(view) == 2.0  # the metric agrees: one of three is uncovered
    (marker,) = uncovered_lines(figure(far))
    assert marker.get_xydata().tolist() == [[20.0, 0.0]]
    labels = [t.get_text() for t in figure(far).legends[0].get_texts()]
    assert "uncovered targets (1 of 3)" in labels
    assert uncovered_lines(figure(near)) == []  # (4, 0) is 3 m from agent 1: covered (<= s)
    assert not any("uncovered" in t.get_text() for t in figure(near).legends[0].get_texts())


def test_diagnostic_panels_have_y_labels_with_units_and_integer_count_ticks():
    rows = [dict(r, targets_covered=min(3, k)) for k, r in enumerate(metric_rows(12))]
    fig = diagnostics_figure(rows, dict(PARAMS, n_targets=3))
    FigureCanvasAgg(fig).draw()
    axes = {ax.get_ylabel(): ax for ax in fig.axes if ax.axison}
    assert set(axes) == {"cost H [m⁴]", "Σᵢ‖pᵢ − O‖ [m]\nO: targets' centre",
                         "mean ‖pᵢ − O‖ [m]", "targets covered", "MST length [m]",
                         "min agent spacing [m]"}
    assert all(ax.get_title() == "" for ax in fig.axes)
    count = axes["targets covered"]
    assert isinstance(count.yaxis.get_major_locator(), MaxNLocator)
    lo, hi = count.get_ylim()
    ticks = [t for t in count.get_yticks() if lo <= t <= hi]
    assert ticks == [0.0, 1.0, 2.0, 3.0]
    assert [ax.get_xlabel() for ax in fig.axes].count("step") == 2  # bottom of each column


def test_trajectory_limits_are_the_data_extent_plus_a_small_margin():
    """A 30 m x 5 m band (the base run's shape) gets a y-range of 5 m + 2 x 4 % of 30 m."""
    records = []
    for k in range(40):
        agents = [{"id": i, "pos": [-9.0 + 0.75 * k, -2.5 + 2.5 * i]} for i in range(3)]
        targets = [{"id": j, "pos": [0.3 * k + 2.0 * j, 2.0]} for j in range(3)]
        records.append({"step": k, "agents": agents, "targets": targets})
    fig = trajectories_figure(records, PARAMS)
    FigureCanvasAgg(fig).draw()  # equal aspect must shrink the box, not widen the limits
    ax = fig.axes[0]
    pts = trajectory_points(records, PARAMS)
    (xmin, ymin), (xmax, ymax) = pts.min(axis=0), pts.max(axis=0)
    pad = MARGIN * max(xmax - xmin, ymax - ymin)
    assert ax.get_xlim() == pytest.approx((xmin - pad, xmax + pad))
    assert ax.get_ylim() == pytest.approx((ymin - pad, ymax + pad))
    assert ax.get_ylim() == pytest.approx((-2.5 - 1.17, 2.5 + 1.17))
    assert ax.get_aspect() == 1.0


def test_formats_write_png_pdf_and_svg_beside_each_other(tmp_path):
    records = synthetic_run(n_steps=4)
    paths = write_plots(tmp_path, records, metric_rows(4), PARAMS, formats=("svg", "pdf"))
    stems = ("final_layout", "trajectories", "metrics", "diagnostics")
    assert paths == [tmp_path / "plots" / f"{s}.{f}" for s in stems for f in ("png", "pdf", "svg")]
    for p in paths:
        head = p.read_bytes()[:400]
        assert {"png": head[:8] == PNG_MAGIC, "pdf": head[:5] == b"%PDF-",
                "svg": b"<svg" in head}[p.suffix[1:]], p
    assert parse_formats("pdf, SVG") == ("png", "pdf", "svg")
    with pytest.raises(ValueError, match="unknown format 'jpg'"):
        parse_formats("png,jpg")


def test_png_is_200_dpi(tmp_path):
    from PIL import Image

    (path,) = plot_layout(tmp_path / "x.png", synthetic_run(n_steps=1)[0], PARAMS)
    assert Image.open(path).info["dpi"] == pytest.approx((200, 200), abs=0.1)


@pytest.mark.plots
def test_covtrack_plot_remakes_a_real_runs_figures(tmp_path):
    res = subprocess.run([sys.executable, "-m", "covtrack", "run", str(BASE), "--centralized",
                          "--rerun", "off", "--no-progress", "--set", "run.steps=5", "--out",
                          str(tmp_path), "--run-id", "r"], capture_output=True, text=True,
                         timeout=240, cwd=REPO)
    assert res.returncode == 0, res.stderr
    plots = tmp_path / "r" / "plots"
    names = ["diagnostics.png", "final_layout.png", "metrics.png", "trajectories.png"]
    assert sorted(p.name for p in plots.iterdir()) == names
    at_the_end = {p.name: p.read_bytes() for p in plots.iterdir()}
    for p in plots.iterdir():
        p.unlink()

    def plot(*flags: str) -> list[Path]:
        res = subprocess.run([sys.executable, "-m", "covtrack", "plot", str(tmp_path / "r"),
                              *flags], capture_output=True, text=True, timeout=240, cwd=REPO)
        assert res.returncode == 0, res.stderr
        return [Path(line) for line in res.stdout.split()]

    written = plot("--format", "png,pdf,svg")  # the paper style, as at the end of the run
    assert len(written) == 12 and sorted(written) == sorted(plots.iterdir())
    for name in ("final_layout", "trajectories", "metrics", "diagnostics"):
        assert_real_png(plots / f"{name}.png")
        assert (plots / f"{name}.png").read_bytes() == at_the_end[f"{name}.png"]
        svg = (plots / f"{name}.svg").read_text()
        assert "N = 6 agents" not in svg and "base.toml" not in svg  # no titles
    assert "uncovered targets (9 of 12)" in (plots / "final_layout.svg").read_text()
    assert "targets' centre" in (plots / "metrics.svg").read_text()
    written = plot("--format", "svg", "--style", "report", "--width", "6")
    assert [p.name for p in written] == ["final_layout.png", "final_layout.svg",
                                         "trajectories.png", "trajectories.svg", "metrics.png",
                                         "metrics.svg", "diagnostics.png", "diagnostics.svg"]
    for name in ("final_layout", "trajectories", "metrics", "diagnostics"):
        svg = (plots / f"{name}.svg").read_text()
        assert "base: boundaries, N = 6 agents, 12 targets, s = 3 m, r = 6 m" in svg
        assert "changed from base.toml: run.steps = 5" in svg
    assert "final layout, step 4" in (plots / "final_layout.svg").read_text()


@pytest.mark.parametrize(("args", "message"), [
    (["nowhere"], "nowhere: not a run directory (no such directory)"),
    (["."], ".: not a run directory (no steps.jsonl)"),
    ([".", "--format", "png,gif"], "--format: unknown format 'gif'"),
])
def test_covtrack_plot_bad_input_is_one_line_and_exit_2(tmp_path, monkeypatch, capsys, args,
                                                        message):
    from covtrack.supervisor.cli import main

    monkeypatch.chdir(tmp_path)
    assert main(["plot", *args]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("covtrack: error: ") and message in err


# --- the public figure functions (covtrack.figures) on a real run, and the animation ---


@pytest.fixture(scope="module")
def real_run(tmp_path_factory) -> Path:
    """A centralised base run of 8 steps (no plots drawn: the figures are made below)."""
    from covtrack.supervisor.run.central import run_centralized

    out = tmp_path_factory.mktemp("figs") / "r"
    run_centralized(scn.load(BASE, ["run.steps=8"]), out, rerun="off", progress=False)
    return out


class _HasPath:  # a Run, as far as the figure functions care
    def __init__(self, path):
        self.path = path


def _texts(fig) -> list[str]:
    return [t.get_text() for t in fig.findobj(lambda a: hasattr(a, "get_text"))]


def test_layout_figure_paper_and_report(real_run):
    from covtrack import figures

    steps = (real_run / "steps.jsonl").read_text().splitlines()
    paper = figures.layout_figure(real_run)
    (ax,) = paper.axes
    assert paper.get_size_inches()[0] == pytest.approx(3.5)
    assert paper.get_suptitle() == "" and ax.get_title() == ""
    assert len(paper.legends) == 1
    agents = [ln for ln in ax.lines if ln.get_marker() == "o" and ln.get_color() == "#d71e1e"]
    assert len(agents) == 1 and len(agents[0].get_xdata()) == 6
    report = figures.layout_figure(_HasPath(real_run), step=3, style="report")
    assert report.get_size_inches()[0] == pytest.approx(7.0)
    assert report.get_suptitle().startswith("base: boundaries, N = 6 agents, 12 targets")
    assert report.axes[0].get_title() == "layout, step 3"  # not the last step
    (red,) = [ln for ln in report.axes[0].lines if ln.get_color() == "#d71e1e"]
    import json

    want = [a["pos"] for a in json.loads(steps[3])["agents"]]
    assert red.get_xydata().tolist() == want  # step 3's positions, not the last step's
    with pytest.raises(ValueError, match=r"step: 99 is not a recorded step .* \(0 to 7\)"):
        figures.layout_figure(real_run, step=99)


def test_trajectories_figure_keeps_overlapping_paths_apart(real_run):
    """Agents 1 and 4 of base.toml share y = 0: different line styles and markers, and the
    solid one under the dashed one."""
    from matplotlib.figure import Figure

    from covtrack import figures

    given = Figure()
    ax = given.add_subplot()
    fig = figures.trajectories_figure(real_run, ax=ax)
    assert fig is given and ax.get_legend() is not None and ax.get_title() == ""
    paths = [ln for ln in ax.lines if len(ln.get_xdata()) == 8 and ln.get_color() != TARGET_GRAY]
    assert len(paths) == 6  # one per agent, 8 steps each
    by_colour = {ln.get_color(): ln for ln in paths}
    one, four = by_colour["C1"], by_colour["C4"]
    assert np.abs(one.get_ydata()).max() < 1e-9 and np.abs(four.get_ydata()).max() < 1e-9
    assert one.get_linestyle() != four.get_linestyle() and one.get_marker() != four.get_marker()
    assert four.get_linestyle() == "-" and one.get_zorder() > four.get_zorder()
    assert four.get_linewidth() > one.get_linewidth()
    assert len({(ln.get_linestyle(), ln.get_marker()) for ln in paths}) == 6
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert [f"agent {i}" for i in range(6)] == [t for t in labels if t.startswith("agent")]


def test_metrics_figure_has_three_panels_with_the_centre_named(real_run):
    from covtrack import figures

    fig = figures.metrics_figure(real_run)
    assert [ax.get_ylabel() for ax in fig.axes] == [
        "targets\ncovered (of 12)", "Σᵢ‖pᵢ − O‖ [m]\nO: targets' centre",
        "coverage\ncost H [m⁴]"]
    assert [ax.get_xlabel() for ax in fig.axes] == ["", "", "step"]
    assert [len(ax.lines) for ax in fig.axes] == [2, 1, 1]  # the curve; + the dashed 12
    assert all(len(ax.lines[0].get_xdata()) == 8 for ax in fig.axes)
    assert fig.get_suptitle() == "" and all(ax.get_title() == "" for ax in fig.axes)
    import csv

    with open(real_run / "metrics.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert list(fig.axes[2].lines[0].get_ydata()) == [float(r["cost_H"]) for r in rows]
    report = figures.metrics_figure(real_run, style="report", width=5, font_size=10)
    assert report.get_size_inches()[0] == pytest.approx(5.0)
    assert report.get_suptitle().startswith("base: boundaries")
    assert report.axes[0].yaxis.label.get_fontsize() == pytest.approx(10.0)
    from matplotlib.figure import Figure

    mine = Figure()
    axes = mine.subplots(3, 1)
    assert figures.metrics_figure(real_run, axes=axes) is mine
    with pytest.raises(ValueError, match="axes: 3 needed, got 2"):
        figures.metrics_figure(real_run, axes=axes[:2])


def test_diagnostics_figure_has_a_panel_per_recorded_metric(real_run):
    from covtrack import figures

    fig = figures.diagnostics_figure(real_run)
    shown = [ax for ax in fig.axes if ax.axison]
    # cost_H, sum, mean, covered, connected, MST, spacing, link ratio, components;
    # no beacons / divergence panels (reliable delivery: empty cells)
    assert len(shown) == 9 and fig.get_size_inches()[0] == pytest.approx(7.0)
    assert "distance to the reliable run [m]" not in [ax.get_ylabel() for ax in shown]


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"style": "poster"}, "style: expected one of paper, report, got 'poster'"),
    ({"width": 0.5}, r"width: must be a number of inches in \[1.5, 20\], got 0.5"),
    ({"font_size": "big"}, r"font_size: must be a number of points in \[4, 24\]"),
])
def test_a_bad_style_argument_names_the_parameter(real_run, kwargs, message):
    from covtrack import figures

    with pytest.raises(ValueError, match=message):
        figures.trajectories_figure(real_run, **kwargs)


def test_animate_writes_one_gif_frame_per_step_within_the_cap(real_run, tmp_path):
    import shutil

    from PIL import Image

    from covtrack import figures
    from covtrack.supervisor.output.figure_animation import frame_indices

    run = tmp_path / "run"
    shutil.copytree(real_run, run)
    written = figures.animate(run)
    assert written[0] == run / "plots" / "run.gif"
    assert [p.suffix for p in written] == [".gif", ".mp4"][:len(written)]
    with Image.open(written[0]) as gif:
        assert gif.n_frames == 8 and gif.size[0] > 400
    capped = figures.animate(run, max_frames=3)
    with Image.open(capped[0]) as gif:
        assert gif.n_frames == 3  # steps 0, 3 and the last, 7
    assert frame_indices(8, 3) == [0, 3, 7] and frame_indices(8) == list(range(8))
    assert frame_indices(1000) == [*range(0, 1000, 5), 999][:199] + [999]
    assert len(frame_indices(1000)) == 200
    long = frame_indices(10_001, 200)  # stride ceil(10001 / 200) = 51, and the last step
    assert len(long) <= 200 and long[:2] == [0, 51] and long[-1] == 10_000


def test_covtrack_plot_animate_prints_what_it_wrote_and_shows_progress(real_run, tmp_path):
    import shutil

    from PIL import Image

    run = tmp_path / "run"
    shutil.copytree(real_run, run)
    res = subprocess.run([sys.executable, "-m", "covtrack", "plot", str(run), "--animate",
                          "--max-frames", "4"], capture_output=True, text=True, timeout=240,
                         cwd=REPO)
    assert res.returncode == 0, res.stderr
    assert res.stdout.split()[0] == str(run / "plots" / "run.gif")
    assert "4/4 frames" in res.stderr
    with Image.open(run / "plots" / "run.gif") as gif:
        assert gif.n_frames == 4
    bad = subprocess.run([sys.executable, "-m", "covtrack", "plot", str(run), "--max-frames",
                          "4"], capture_output=True, text=True, timeout=240, cwd=REPO)
    assert bad.returncode == 2 and "--max-frames: only with --animate" in bad.stderr


def test_importing_the_figure_entry_points_loads_no_matplotlib_or_pandas():
    """covtrack.figures and the plot command import matplotlib on their first call only, and
    the robot processes (which import the CLI module) load neither matplotlib nor pandas."""
    code = ("import sys; import covtrack.figures, covtrack.supervisor.output.figures_cli, "
            "covtrack.agent.main, covtrack.target.main; "
            "print(sorted(m for m in ('matplotlib', 'pandas', 'PIL') if m in sys.modules))")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120, cwd=REPO)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "[]"


def test_animate_without_ffmpeg_writes_the_gif_only(real_run, tmp_path, monkeypatch):
    import shutil

    from covtrack.supervisor.output import figure_animation

    run = tmp_path / "run"
    shutil.copytree(real_run, run)
    monkeypatch.setattr(figure_animation.shutil, "which", lambda name: None)
    from covtrack import figures

    assert figures.animate(run, max_frames=2) == [run / "plots" / "run.gif"]
    assert not (run / "plots" / "run.mp4").exists()


@pytest.mark.skipif(__import__("shutil").which("ffmpeg") is None, reason="no ffmpeg on PATH")
def test_animate_with_ffmpeg_writes_an_mp4_too(real_run, tmp_path):
    import shutil

    from covtrack import figures

    run = tmp_path / "run"
    shutil.copytree(real_run, run)
    gif, mp4 = figures.animate(run, max_frames=4)
    assert (gif.name, mp4.name) == ("run.gif", "run.mp4")
    assert mp4.read_bytes()[4:8] == b"ftyp" and mp4.stat().st_size > 1000
