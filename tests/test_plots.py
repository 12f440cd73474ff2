"""The paper-style figures are written as real, non-trivial PNGs."""

from __future__ import annotations

import math

import matplotlib.image as mpimg
import numpy as np
import pytest

from covtrack.supervisor.output.plots import plot_sweep, write_plots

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
def test_write_plots_makes_three_real_pngs(tmp_path, method):
    records = synthetic_run()
    paths = write_plots(tmp_path, records, metric_rows(len(records)), dict(PARAMS, method=method))
    names = ["final_layout.png", "trajectories.png", "metrics.png"]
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


def test_static_area_without_targets_or_metrics(tmp_path):
    records = synthetic_run(n_steps=3, n_targets=0)
    for rec in records:
        rec["rect"] = None
    params = dict(PARAMS, method="static", area=[-2.0, 12.0, -6.0, 6.0])
    layout, trajectories, metrics = write_plots(tmp_path, records, [], params)
    assert_real_png(layout)
    assert_real_png(trajectories)
    assert metrics.read_bytes()[:8] == PNG_MAGIC  # a placeholder: "no metrics recorded"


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
    assert out == tmp_path / "sweep" / "velocity.png"
    assert_real_png(out)
