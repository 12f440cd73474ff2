"""The per-agent step (common.control.pipeline) that the centralised simulator and the agent
protocol share: radio model, Q, Cao's cell and centroid, Ando limit, report fields."""

from __future__ import annotations

import dataclasses
import inspect
import math

import pytest

from covtrack.common.centralized import agent_record
from covtrack.common.control.lloyd import Params
from covtrack.common.control.motion import drive_unicycle, goal_position
from covtrack.common.control.pipeline import act, sense
from covtrack.common.protocol.messages import Done
from covtrack.common.scenario.schema import from_dict

ROOT3 = math.sqrt(3.0)


def params(**agents) -> Params:
    raw = {"run": {"steps": 1},
           "agents": {"positions": [[0.0, 0.0], [2.0, 0.0], [7.0, 0.0]],
                      "sensing_radius_m": 2.0, "comm_radius_m": 6.0, **agents}}
    return Params.from_scenario(from_dict(raw))


def disk_cut_centroid_x(radius: float, d: float) -> float:
    """x of the centroid of the disk B(0, R) cut by the half-plane x <= d (0 <= d < R)."""
    segment = radius**2 * math.acos(d / radius) - d * math.sqrt(radius**2 - d**2)
    moment = 2.0 * (radius**2 - d**2) ** 1.5 / 3.0
    return -moment / (math.pi * radius**2 - segment)


def test_sense_hears_within_r_and_cuts_the_cell_at_the_bisector():
    p = params()
    s = sense((0.0, 0.0), [(2, (7.0, 0.0)), (1, (2.0, 0.0))], None, False, [], p)
    assert list(s.heard.items()) == [(1, (2.0, 0.0))]  # agent 2 is 7 m away, beyond r = 6 m
    assert s.links(0) == {1: (2.0, 0, 1)}
    assert s.coverage.voronoi == (1,)
    # W_0 = B(0, 2) ∩ {x <= 1}: centroid x = -2√3 / (8π/3 + √3)
    want = -2 * ROOT3 / (8 * math.pi / 3 + ROOT3)
    assert s.coverage.centroid[0] == pytest.approx(want, abs=1e-12)
    assert s.coverage.centroid[0] == pytest.approx(disk_cut_centroid_x(2.0, 1.0), abs=1e-12)
    assert s.coverage.centroid[1] == pytest.approx(0.0, abs=1e-12)


def test_the_rectangle_bounds_only_a_boundary_agent():
    p = params()
    rect = (-10.0, 0.5, -10.0, 10.0)
    inner = sense((0.0, 0.0), [(1, (2.0, 0.0))], rect, False, [], p)
    edge = sense((0.0, 0.0), [(1, (2.0, 0.0))], rect, True, [], p)
    assert not inner.boundary and edge.boundary
    assert inner.coverage.centroid[0] == pytest.approx(disk_cut_centroid_x(2.0, 1.0), abs=1e-12)
    assert edge.coverage.centroid[0] == pytest.approx(disk_cut_centroid_x(2.0, 0.5), abs=1e-12)
    assert edge.coverage.centroid[0] == pytest.approx(-0.5859525564873909, abs=1e-12)


def test_act_applies_the_ando_limit_from_the_belief_with_the_tree_beacons():
    p = params()
    belief = (0.25, 0.0)
    s = sense(belief, [(1, (2.0, 0.0)), (2, (5.5, 1.0))], None, False, [], p)
    assert sorted(s.heard) == [1, 2]
    out = act((0.0, 0.0), 0.0, s, [2], p)
    want = goal_position(belief, s.coverage.centroid, [(5.5, 1.0)], p.link_radius)
    assert out.goal == out.command == want
    assert out.goal != s.coverage.centroid  # partner 2 is ~5.3 m away: the limit binds
    mid = ((belief[0] + 5.5) / 2, 0.5)  # the goal stays within r/2 of the link's midpoint
    assert math.dist(out.goal, mid) == pytest.approx(p.link_radius * (1 - 1e-9), abs=1e-12)
    rep = out.report()
    assert rep["pos"] == (0.0, 0.0) and rep["goal"] == want and rep["mst"] == (2,)
    assert rep["voronoi"] == (1,) and rep["heading"] is None and rep["command"] is None


def test_unicycle_reports_heading_and_command():
    p = params(kinematics="unicycle")
    s = sense((0.0, 0.0), [(1, (2.0, 0.0))], None, False, [], p)
    out = act((0.0, 0.0), 0.5, s, [1], p)
    reached, heading = drive_unicycle((0.0, 0.0), 0.5, out.command, p.unicycle)
    assert out.command == s.coverage.centroid
    assert (out.goal, out.heading) == (reached, heading)
    assert out.goal != out.command
    rep = out.report()
    assert rep["heading"] == heading and rep["command"] == out.command and rep["goal"] == reached


def test_report_fields_are_those_of_done_and_of_the_step_record():
    out = act((0.0, 0.0), 0.0, sense((0.0, 0.0), [], None, False, [], params()), [], params())
    keys = set(out.report())
    done = {f.name for f in dataclasses.fields(Done)} - {"step", "agent_id", "counters"}
    record = set(inspect.signature(agent_record).parameters) - {"i"}
    assert keys == done == record
    assert out.report()["cell"] and out.report()["voronoi"] == () and out.report()["mst"] == ()
