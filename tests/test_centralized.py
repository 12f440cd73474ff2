"""Tests for common.centralized: the golden regression of the base scenario, and step invariants.

Golden file: tests/golden/base_steps.jsonl — positions, goals, centroids, Voronoi sets, boundary
agents, Q(k) and MST edges of all 60 steps of scenarios/base.toml, from the centralised simulator.
Regenerate it (only after a change meant to alter the numbers) from the repository root with

    .venv/bin/python -m tests.golden_regen
"""

from __future__ import annotations

import importlib.util
import json
import math
from pathlib import Path

import numpy as np
import pytest

from covtrack.common.centralized import initial_state, simulate_step, step_rect, target_positions
from covtrack.common.control.lloyd import Params
from covtrack.common.control.tracking import bounding_rect
from covtrack.common.scenario.schema import from_dict, load

HERE = Path(__file__).resolve().parent
TOL = 1e-9


def _golden_regen():
    """tests/golden_regen.py, loaded by path (works with or without tests/__init__.py)."""
    spec = importlib.util.spec_from_file_location("golden_regen", HERE / "golden_regen.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def base_run():
    return _golden_regen().base_records()


def _close(a, b, path=""):
    """Structural equality, floats within TOL."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and set(a) == set(b), path
        for k in a:
            _close(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), path
        for n, (x, y) in enumerate(zip(a, b, strict=True)):
            _close(x, y, f"{path}[{n}]")
    elif isinstance(a, float) or isinstance(b, float):
        assert abs(a - b) <= TOL, f"{path}: {a} != {b}"
    else:
        assert a == b, f"{path}: {a!r} != {b!r}"


def test_base_scenario_matches_the_golden_file(base_run):
    golden = [json.loads(line) for line in (HERE / "golden" / "base_steps.jsonl").open()]
    assert len(golden) == len(base_run) == 60
    for k, (want, got) in enumerate(zip(golden, base_run, strict=True)):
        _close(want, got, f"step {k}")


def test_base_golden_is_a_consistent_run(base_run):
    """Sanity of what the golden file freezes: a chained run that tracks the formation."""
    for prev, cur in zip(base_run, base_run[1:], strict=False):
        assert cur["positions"] == prev["goals"]  # integrator: p(k+1) = goal(k)
    first, last = base_run[0], base_run[-1]
    assert first["rect"] == [-9.0, 3.0, -2.5, 2.5]  # agents at x = -9, targets up to x = 3
    # all seven lattice links tie at 2.5 m: the ids pick (0,1), (0,3), (1,2), (1,4), (2,5)
    assert first["mst_edges"] == [[0, 1], [0, 3], [1, 2], [1, 4], [2, 5]]
    # the formation moved 59 · 0.3 m; the agents followed it: their mean x is inside it
    tx = [t[0] for t in last["targets"]]
    assert min(tx) == pytest.approx(-3.0 + 59 * 0.3)
    assert min(tx) < np.mean([p[0] for p in last["positions"]]) < max(tx)
    for rec in base_run:  # Voronoi neighbours are symmetric
        vor = dict(zip(rec["ids"], rec["voronoi"], strict=True))
        assert all(i in vor[j] for i in vor for j in vor[i])


def test_step_record_invariants():
    """One step of a small importance run: fields, Q, tree, centroid inside the drawn cell."""
    sc = from_dict({
        "run": {"steps": 3},
        "agents": {"positions": [[0.0, 0.0], [2.0, 0.5], [1.0, 2.5], [3.5, 2.5]]},
        "tracking": {"method": "importance", "area": [-5.0, 10.0, -5.0, 10.0]},
        "targets": {"formation": {"kind": "grid", "rows": 2, "cols": 2, "spacing_m": 1.0,
                                  "center": [6.0, 3.0]},
                    "motion": {"kind": "static"}},
    })
    params = Params.from_scenario(sc)
    record, nxt = simulate_step(sc, params, initial_state(sc))
    assert record["rect"] is None and nxt.step == 1
    assert record["targets"] == [{"id": t, "pos": list(p)}
                                 for t, p in enumerate(target_positions(sc, 0))]
    from shapely.geometry import Point, Polygon

    for a in record["agents"]:
        assert Polygon(a["cell"]).buffer(1e-9).contains(Point(a["centroid"]))
        # every agent moves towards the targets (they are all to the right)
        assert a["goal"][0] > a["pos"][0]
        assert math.dist(a["goal"], a["pos"]) <= math.dist(a["centroid"], a["pos"]) + 1e-12


def test_step_rect_is_the_bounding_rectangle_of_agents_and_targets():
    sc = load(HERE.parent / "scenarios" / "base.toml")
    params = Params.from_scenario(sc)
    st = initial_state(sc)
    targets = target_positions(sc, 0)
    rect, boundary = step_rect(params, st.positions, targets)
    assert rect == bounding_rect([*st.positions.values(), *targets])
    assert boundary == [0, 1, 2, 3, 4, 5]  # at step 0 every disk (s = 3) sticks out of Q


def test_simulation_is_deterministic():
    sc = load(HERE.parent / "scenarios" / "base.toml")
    params = Params.from_scenario(sc)
    a = b = initial_state(sc)
    for _ in range(5):
        ra, a = simulate_step(sc, params, a)
        rb, b = simulate_step(sc, params, b)
        assert ra == rb
