"""Tests for common/control/trajectories.py and formations.py: formations' geometry and the
motions' closed forms."""

import ast
import dataclasses
import itertools
import math
import re
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from covtrack.common.control.trajectories import (
    Formation,
    Motion,
    along_polyline,
    count,
    formation_center,
    initial_positions,
    position,
    positions,
    start_positions,
    validate,
)

CONTROL = Path(__file__).resolve().parents[1] / "common" / "control"
MODULES = {name: CONTROL / f"{name}.py" for name in ("trajectories", "formations")}
# the only project modules they may import (both standard library only themselves)
LIGHT = {"covtrack.common.types", "covtrack.common.control.formations"}


def _centroid(points):
    n = len(points)
    return (sum(p[0] for p in points) / n, sum(p[1] for p in points) / n)


def _approx_points(points, abs_tol=1e-12):
    return [pytest.approx(p, abs=abs_tol) for p in points]


# ------------------------------------------------------------------ formations


def test_grid_geometry_ids_spacing_and_centroid():
    f = Formation("grid", rows=3, cols=4, spacing_m=1.5, center=(2.0, -1.0))
    pts = initial_positions(f)
    assert count(f) == 12 and len(pts) == 12
    assert _centroid(pts) == pytest.approx((2.0, -1.0), abs=1e-12)
    assert pts[0] == pytest.approx((2.0 - 2.25, -1.0 - 1.5))  # row 0 is the lowest
    for r, c in itertools.product(range(3), range(4)):
        x, y = pts[r * 4 + c]
        if c + 1 < 4:  # neighbour along x, same row
            assert pts[r * 4 + c + 1] == pytest.approx((x + 1.5, y))
        if r + 1 < 3:  # neighbour along y, same column
            assert pts[(r + 1) * 4 + c] == pytest.approx((x, y + 1.5))
    nearest = min(math.dist(a, b) for a, b in itertools.combinations(pts, 2))
    assert nearest == pytest.approx(1.5)


def test_triangle_of_ten_is_an_equilateral_lattice_centred_on_center():
    f = Formation("triangle", rows=4, spacing_m=0.8, center=(1.0, 3.0))
    pts = initial_positions(f)
    assert count(f) == 10 and len(pts) == 10
    assert _centroid(pts) == pytest.approx((1.0, 3.0), abs=1e-12)
    for i, p in enumerate(pts):
        nearest = min(math.dist(p, q) for j, q in enumerate(pts) if j != i)
        assert nearest == pytest.approx(0.8, abs=1e-12)
    unit_pairs = [1 for a, b in itertools.combinations(pts, 2) if abs(math.dist(a, b) - 0.8) < 1e-9]
    assert len(unit_pairs) == 18  # 3 edges for each of the 6 upward unit triangles
    levels = sorted({round(y, 9) for _, y in pts}, reverse=True)
    assert [sum(1 for _, y in pts if round(y, 9) == lv) for lv in levels] == [1, 2, 3, 4]
    assert pts[0][1] == max(y for _, y in pts)  # apex, id 0, towards +y
    assert levels[0] - levels[1] == pytest.approx(0.8 * math.sqrt(3) / 2)


def test_points_formation_is_taken_as_given_and_centred_on_its_mean():
    f = Formation("points", points=((0, 0), (4, 2), (2, 7)), center=(100.0, 100.0))
    assert count(f) == 3
    assert initial_positions(f) == [(0.0, 0.0), (4.0, 2.0), (2.0, 7.0)]
    assert formation_center(f) == pytest.approx((2.0, 3.0))


# ------------------------------------------------------------------ static, linear


def test_static_never_moves():
    f = Formation("grid", rows=2, cols=2, center=(1.0, 1.0))
    m = Motion("static")
    assert positions(f, m, 0) == positions(f, m, 1000) == initial_positions(f)


def test_linear_is_an_exact_rigid_translation():
    f = Formation("grid", rows=1, cols=2, spacing_m=2.0, center=(0.0, 0.0))
    m = Motion("linear", velocity_m_per_step=(0.3, -0.1))
    assert position(f, m, 0, 0) == (-1.0, 0.0)
    assert position(f, m, 0, 10) == pytest.approx((2.0, -1.0), abs=1e-12)
    assert position(f, m, 1, 10) == pytest.approx((4.0, -1.0), abs=1e-12)
    assert position(f, m, 1, 60) == pytest.approx((19.0, -6.0), abs=1e-12)


# ------------------------------------------------------------------ u_turn


def _check_u_turn(f: Formation, m: Motion) -> int:
    """Assert the straight-semicircle-straight closed form; return the number of curve steps."""
    v, xc, yc = m.speed_m_per_step, m.turn_x_m, m.turn_center_y_m
    starts = initial_positions(f)
    ends = [(xc - x0) + math.pi * abs(y0 - yc) for x0, y0 in starts]
    n_steps = math.ceil(max(ends) / v) + 5
    traj = [positions(f, m, k) for k in range(n_steps + 1)]
    curve_steps = 0
    for i, (x0, y0) in enumerate(starts):
        r, a, end = abs(y0 - yc), xc - x0, ends[i]
        for k in range(n_steps):
            p, q = traj[k][i], traj[k + 1][i]
            s0, s1 = v * k, v * (k + 1)
            step = math.dist(p, q)
            if s1 <= a or s0 >= end:  # both on a straight
                assert step == pytest.approx(v, abs=1e-9)
            elif a <= s0 and s1 <= end:  # both on the semicircle: chord of an arc of length v
                assert step == pytest.approx(2 * r * math.sin(v / (2 * r)), abs=1e-9)
                curve_steps += 1
            else:  # straddles a junction: continuous, never faster than v
                assert step <= v + 1e-9
            if s0 <= a:
                assert p == pytest.approx((x0 + s0, y0), abs=1e-9)
            elif s0 <= end:
                assert math.dist(p, (xc, yc)) == pytest.approx(r, abs=1e-9)
                assert p[0] >= xc - 1e-9
            else:
                assert p == pytest.approx((xc - (s0 - end), 2 * yc - y0), abs=1e-9)
    return curve_steps


def test_u_turn_paper_experiment_radii_and_speed():
    # Sec. 7: 3x4 formation, 35 mm/step, inner radius 150 mm, outer 750 mm.
    f = Formation("grid", rows=3, cols=4, spacing_m=0.3, center=(-1.0, 0.45))
    m = Motion("u_turn", speed_m_per_step=0.035, turn_x_m=0.0, turn_center_y_m=0.0)
    radii = sorted({round(abs(y - m.turn_center_y_m), 12) for _, y in initial_positions(f)})
    assert radii == [0.15, 0.45, 0.75]
    assert _check_u_turn(f, m) > 100
    # Front target of the outer row: 0.55 m of straight, then the 0.75 m semicircle.
    assert initial_positions(f)[11] == pytest.approx((-0.55, 0.75))
    theta = (40 * 0.035 - 0.55) / 0.75
    expected = (0.75 * math.sin(theta), 0.75 * math.cos(theta))
    assert position(f, m, 11, 40) == pytest.approx(expected, abs=1e-12)
    # Rear target of the inner row: 1.45 m of straight, 0.15 m semicircle, then back along -x.
    back = 60 * 0.035 - 1.45 - 0.15 * math.pi
    assert position(f, m, 0, 60) == pytest.approx((-back, -0.15), abs=1e-12)


@pytest.mark.parametrize("above", [False, True])
@pytest.mark.parametrize("v", [0.05, 0.3, 0.7])
def test_u_turn_sweep(v, above):
    f = Formation("grid", rows=3, cols=4, spacing_m=0.5, center=(1.0, 2.0))
    yc = 2.0 + (0.9 if above else -0.9)  # 0.4 m beyond the nearest row
    m = Motion("u_turn", speed_m_per_step=v, turn_x_m=2.5, turn_center_y_m=yc)
    _check_u_turn(f, m)


@settings(max_examples=30, deadline=None)
@given(
    rows=st.integers(1, 4),
    cols=st.integers(1, 4),
    spacing=st.floats(0.1, 1.5),
    v=st.floats(0.05, 1.0),
    gap=st.floats(0.01, 2.0),
    extra=st.floats(0.0, 3.0),
    above=st.booleans(),
)
def test_u_turn_property(rows, cols, spacing, v, gap, extra, above):
    f = Formation("grid", rows=rows, cols=cols, spacing_m=spacing, center=(-2.0, 1.0))
    half_height = (rows - 1) / 2 * spacing
    yc = 1.0 + (half_height + gap) * (1 if above else -1)
    xt = -2.0 + (cols - 1) / 2 * spacing + extra
    _check_u_turn(f, Motion("u_turn", speed_m_per_step=v, turn_x_m=xt, turn_center_y_m=yc))


# ------------------------------------------------------------------ separating, crossing


def test_separating_from_one_point_distance_grows_2v_per_step():
    f = Formation("points", points=((1.0, 2.0), (1.0, 2.0)))
    m = Motion("separating", speed_m_per_step=0.25, direction=(3.0, 4.0))  # normalised to (.6, .8)
    for k in range(0, 40, 3):
        p, q = positions(f, m, k)
        assert p == pytest.approx((1.0 + 0.15 * k, 2.0 + 0.2 * k), abs=1e-12)
        assert q == pytest.approx((1.0 - 0.15 * k, 2.0 - 0.2 * k), abs=1e-12)
        assert math.dist(p, q) == pytest.approx(0.5 * k, abs=1e-12)


def test_separating_from_apart_along_direction():
    f = Formation("grid", rows=1, cols=2, spacing_m=1.0)  # target 0 at x=-0.5, target 1 at +0.5
    m = Motion("separating", speed_m_per_step=0.3, direction=(-2.0, 0.0))
    for k in range(20):
        p, q = positions(f, m, k)
        assert math.dist(p, q) == pytest.approx(1.0 + 0.6 * k, abs=1e-12)
        assert p[1] == q[1] == 0.0


def test_crossing_curves_cross_at_the_centre_and_end_at_cx_plus_l():
    f = Formation("points", points=((0.0, 0.0), (2.0, 1.0)))  # centre (1, 0.5)
    m = Motion("crossing", speed_m_per_step=0.5, half_length_m=5.0, amplitude_m=2.0)
    assert start_positions(f, m) == [(-4.0, -1.5), (-4.0, 2.5)]
    assert start_positions(f, m) != initial_positions(f)
    assert positions(f, m, 10) == [(1.0, 0.5), (1.0, 0.5)]  # both at the centre, same k
    for k in range(20):
        (x0, y0), (x1, y1) = positions(f, m, k)
        assert x0 == x1 == pytest.approx(-4.0 + 0.5 * k, abs=1e-12)
        curve = 2.0 * math.sin(math.pi / 2 * (x0 - 1.0) / 5.0)
        assert (y0, y1) == pytest.approx((0.5 + curve, 0.5 - curve), abs=1e-12)
        if k != 10:
            assert (y0 < y1) == (k < 10)  # they swap sides exactly once
    for k in (20, 21, 100):
        assert positions(f, m, k) == [(6.0, 2.5), (6.0, -1.5)]


# ------------------------------------------------------------------ waypoints


def test_waypoints_rigid_speed_v_and_stop_at_the_end():
    f = Formation("grid", rows=2, cols=2, spacing_m=1.0, center=(5.0, 5.0))
    m = Motion("waypoints", speed_m_per_step=0.5, waypoints=((0.0, 0.0), (3.0, 0.0), (3.0, 4.0)))
    offsets = [(x - 5.0, y - 5.0) for x, y in initial_positions(f)]
    centres = [_centroid(positions(f, m, k)) for k in range(20)]
    assert start_positions(f, m) == _approx_points([(dx, dy) for dx, dy in offsets])
    assert centres[6] == pytest.approx((3.0, 0.0), abs=1e-12)  # the corner
    for k in range(14):  # length 7 at 0.5 m/step; corner at k = 6
        assert math.dist(centres[k], centres[k + 1]) == pytest.approx(0.5, abs=1e-9)
    for k in range(14, 20):
        assert centres[k] == pytest.approx((3.0, 4.0), abs=1e-12)
    for k in (0, 3, 9, 19):
        got = positions(f, m, k)
        assert got == _approx_points(
            [(centres[k][0] + dx, centres[k][1] + dy) for dx, dy in offsets]
        )


def test_waypoints_corner_step_is_shorter_and_duplicates_are_skipped():
    f = Formation("points", points=((1.0, 1.0),))
    m = Motion("waypoints", speed_m_per_step=0.4, waypoints=((0, 0), (0, 0), (3, 0), (3, 4)))
    traj = [position(f, m, 0, k) for k in range(25)]
    steps = [math.dist(a, b) for a, b in zip(traj, traj[1:], strict=False)]
    assert steps[7] < 0.4 - 1e-3  # k = 7 -> 8 cuts the corner at arc length 3 (k = 7.5)
    for k, d in enumerate(steps[:17]):
        if k != 7:
            assert d == pytest.approx(0.4, abs=1e-9)
    assert traj[18:] == [(3.0, 4.0)] * 7  # length 7 reached at k = 17.5
    assert along_polyline(((0, 0), (3, 0)), 1.5) == (1.5, 0.0)


# ------------------------------------------------------------------ stop, consistency

GRID = Formation("grid", rows=3, cols=4, spacing_m=1.0, center=(0.0, 2.0))
PAIR = Formation("points", points=((0.0, 0.0), (1.0, 0.0)))
MOVING = [
    (GRID, Motion("linear")),
    (GRID, Motion("u_turn", turn_x_m=3.0, turn_center_y_m=0.5)),
    (PAIR, Motion("separating")),
    (PAIR, Motion("crossing")),
    (GRID, Motion("waypoints", waypoints=((0.0, 0.0), (10.0, 10.0)))),
]


@pytest.mark.parametrize(("f", "m"), MOVING, ids=[m.kind for _, m in MOVING])
def test_stop_after_steps_freezes_every_moving_kind(f, m):
    stopped = dataclasses.replace(m, stop_after_steps=7)
    assert positions(f, stopped, 6) == positions(f, m, 6) != positions(f, m, 7)
    for k in (7, 8, 50):
        assert positions(f, stopped, k) == positions(f, m, 7)


@pytest.mark.parametrize(("f", "m"), MOVING, ids=[m.kind for _, m in MOVING])
def test_positions_equals_position_for_every_id(f, m):
    validate(f, m)
    for k in (0, 1, 5, 23, 80):
        assert positions(f, m, k) == [position(f, m, i, k) for i in range(count(f))]
    assert start_positions(f, m) == positions(f, m, 0)


def test_position_rejects_bad_id_and_step():
    m = Motion("static")
    with pytest.raises(ValueError, match=r"target_id must be an integer >= 0 and <= 11, got 12"):
        position(GRID, m, 12, 0)
    with pytest.raises(ValueError, match=r"k must be an integer >= 0, got -1"):
        position(GRID, m, 0, -1)
    with pytest.raises(ValueError, match=r"k must be an integer"):
        positions(GRID, m, 1.5)


# ------------------------------------------------------------------ validation

NAN, INF = float("nan"), float("inf")
STATIC = Motion("static")
BAD = [
    (Formation("hex"), STATIC, "formation.kind must be one of"),
    (Formation("grid", rows=0), STATIC, "formation.rows must be an integer >= 1, got 0"),
    (Formation("grid", rows=2.5), STATIC, "formation.rows"),
    (Formation("grid", cols=-1), STATIC, "formation.cols"),
    (Formation("grid", spacing_m=0.0), STATIC, "formation.spacing_m must be > 0, got 0.0"),
    (Formation("triangle", spacing_m=NAN), STATIC, "formation.spacing_m must be finite"),
    (Formation("grid", center=(INF, 0.0)), STATIC, "formation.center[0] must be finite"),
    (Formation("grid", center=(1.0, 2.0, 3.0)), STATIC, "formation.center must be a pair"),
    (Formation("points"), STATIC, "formation.points must hold at least 1"),
    (Formation("points", points=((0.0, NAN),)), STATIC, "formation.points[0][1] must be finite"),
    (Formation("grid", points=((0.0, 0.0),)), STATIC, "formation.points must be empty"),
    (GRID, Motion("teleport"), "motion.kind must be one of"),
    (GRID, Motion("u_turn", speed_m_per_step=-1), "motion.speed_m_per_step must be > 0, got -1"),
    (PAIR, Motion("separating", speed_m_per_step=0.0), "motion.speed_m_per_step must be > 0"),
    (PAIR, Motion("crossing", speed_m_per_step=NAN), "motion.speed_m_per_step must be finite"),
    (GRID, Motion("linear", velocity_m_per_step=(NAN, 0.0)), "motion.velocity_m_per_step[0]"),
    (GRID, Motion("u_turn", turn_x_m=3.0, turn_center_y_m=2.0), "motion.turn_center_y_m"),
    (GRID, Motion("u_turn", turn_x_m=1.0, turn_center_y_m=0.5), "motion.turn_x_m must be >="),
    (GRID, Motion("separating"), "formation must have exactly 2 targets"),
    (Formation("points", points=((0, 0),) * 3), Motion("crossing"), "exactly 2 targets"),
    (PAIR, Motion("separating", direction=(0.0, 0.0)), "motion.direction must be a non-zero"),
    (PAIR, Motion("crossing", half_length_m=0.0), "motion.half_length_m must be > 0"),
    (PAIR, Motion("crossing", amplitude_m=-1.0), "motion.amplitude_m must be > 0"),
    (PAIR, Motion("crossing", amplitude_m="2"), "motion.amplitude_m must be a number"),
    (GRID, Motion("waypoints", waypoints=((0.0, 0.0),)), "motion.waypoints must have >= 2"),
    (GRID, Motion("waypoints", waypoints=((0, 0), (INF, 0))), "motion.waypoints[1][0]"),
    (GRID, Motion("linear", waypoints=((0, 0), (1, 0))), "motion.waypoints must be empty"),
    (GRID, Motion("linear", stop_after_steps=-1), "motion.stop_after_steps"),
    (GRID, Motion("linear", stop_after_steps=1.5), "motion.stop_after_steps"),
    (GRID, Motion("static", turn_x_m=INF), "motion.turn_x_m must be finite"),
]


@pytest.mark.parametrize(("f", "m", "message"), BAD, ids=[b[2][:40] for b in BAD])
def test_validate_names_the_offending_field(f, m, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        validate(f, m)
    with pytest.raises(ValueError, match=re.escape(message)):
        positions(f, m, 0)


def test_validate_accepts_good_specs():
    for f, m in MOVING:
        assert validate(f, m) is None
    assert validate(Formation("triangle", rows=4), STATIC) is None


def test_u_turn_error_names_the_target():
    m = Motion("u_turn", turn_x_m=0.0, turn_center_y_m=0.5)
    with pytest.raises(ValueError, match=r"got 0\.0 \(target 2 starts at x = 0\.5\)"):
        validate(GRID, m)


# ------------------------------------------------------------------ lightness


@pytest.mark.parametrize("name", list(MODULES))
def test_module_imports_only_the_standard_library(name):
    tree = ast.parse(MODULES[name].read_text())
    modules = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            modules |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            assert node.level == 0, "no relative imports"
            modules.add(node.module)
    ours = {m for m in modules if m.split(".")[0] == "covtrack"}
    roots = {m.split(".")[0] for m in modules - ours}
    assert roots, "the parser found the imports"
    assert ours <= LIGHT, ours - LIGHT
    assert roots <= set(sys.stdlib_module_names), roots - set(sys.stdlib_module_names)
    assert not roots & {"numpy", "scipy", "shapely", "zenoh", "rerun"}


def test_importing_the_module_loads_no_numpy():
    code = ("import sys, covtrack.common.control.trajectories; "
            "print(sorted({'numpy', 'scipy'} & set(sys.modules)))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", "common/__init__.py or trajectories.py pulls in numpy/scipy"
