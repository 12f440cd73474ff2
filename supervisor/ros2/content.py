"""The ROS 2 messages of one completed step (a step record of ``steps.jsonl`` and its metrics
row), as the mirror publishes them and the bag records them (docs/ros2.md, "Topics").

- ``/covtrack/agents``, ``/covtrack/targets``: ``geometry_msgs/PoseArray`` in frame ``map``, the
  positions p(k) and o(k) in id order (as ``positions.csv``); an agent's orientation is its
  heading (unicycle), else the identity.
- ``/covtrack/markers``: ``visualization_msgs/MarkerArray``: a DELETEALL, then the coverage
  regions W_i (ns ``cells``, id = agent id, closed line strips), the sensing disks B(p_i, s)
  (ns ``sensing``, 48-segment circles), the kept tree (ns ``tree``, one line list, an edge per
  pair of points, in ``mst_edges`` order) and the rectangle Q(k) (ns ``rect``; the fixed area
  for ``importance`` and ``static``).
- ``/covtrack/step``: ``std_msgs/Float64MultiArray``: ``STEP_FIELDS`` in order; the layout's
  one dimension is labelled with their names.

Every header is stamped k · ``[ros2] step_s``.
"""

from __future__ import annotations

import math

from covtrack.runtime.ros2 import msgs as M
from covtrack.runtime.ros2.bridge import quaternion

FRAME = "map"
TOPICS = ("/covtrack/agents", "/covtrack/targets", "/covtrack/markers", "/covtrack/step")
STEP_FIELDS = ("step", "time_s", "cost_H", "targets_covered", "connected", "mst_length",
               "sum_dist_to_center", "min_agent_spacing", "boundary_agents")
CIRCLE = 48
CELL, DISK, TREE, RECT = (0.1, 0.3, 0.9, 1.0), (0.47, 0.63, 1.0, 0.6), \
    (0.35, 0.35, 0.35, 1.0), (0.86, 0.12, 0.12, 1.0)
_UNIT = [(math.cos(2 * math.pi * n / CIRCLE), math.sin(2 * math.pi * n / CIRCLE))
         for n in range(CIRCLE + 1)]


def _header(k: int, step_s: float) -> M.Header:
    return M.Header(M.stamp(k * step_s), FRAME)


def pose_array(items: list[dict], header: M.Header) -> M.PoseArray:
    return M.PoseArray(header, [M.Pose(M.Point(float(it["pos"][0]), float(it["pos"][1]), 0.0),
                                       quaternion(it.get("heading") or 0.0)) for it in items])


def _marker(header, ns: str, i: int, kind: int, points, color, width: float) -> M.Marker:
    return M.Marker(header=header, ns=ns, id=i, type=kind, action=M.ADD,
                    scale=M.Vector3(width, 0.0, 0.0), color=M.ColorRGBA(*color),
                    points=[M.Point(float(x), float(y), 0.0) for x, y in points])


def markers(record: dict, header: M.Header, sensing_radius: float, area) -> M.MarkerArray:
    agents = record["agents"]
    out = [M.Marker(header=header, action=M.DELETEALL)]
    for a in agents:
        cell = a.get("cell") or []
        if len(cell) >= 3:
            out.append(_marker(header, "cells", a["id"], M.LINE_STRIP, [*cell, cell[0]], CELL,
                               0.03))
    for a in agents:
        x, y = a["pos"]
        circle = [(x + sensing_radius * c, y + sensing_radius * s) for c, s in _UNIT]
        out.append(_marker(header, "sensing", a["id"], M.LINE_STRIP, circle, DISK, 0.01))
    where = {a["id"]: a["pos"] for a in agents}
    edges = [where[e] for edge in record["mst_edges"] for e in edge]
    out.append(_marker(header, "tree", 0, M.LINE_LIST, edges, TREE, 0.05))
    rect = record.get("rect") or area
    if rect is not None:
        x0, x1, y0, y1 = rect
        box = [(x0, y0), (x1, y0), (x1, y1), (x0, y1), (x0, y0)]
        out.append(_marker(header, "rect", 0, M.LINE_STRIP, box, RECT, 0.04))
    return M.MarkerArray(out)


def step_values(k: int, step_s: float, row: dict) -> M.Float64MultiArray:
    values = [float(k), k * step_s, *(_number(row.get(f)) for f in STEP_FIELDS[2:])]
    dim = M.MultiArrayDimension(",".join(STEP_FIELDS), len(values), len(values))
    return M.Float64MultiArray(M.MultiArrayLayout([dim], 0), values)


def _number(v) -> float:
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def step_messages(record: dict, row: dict, step_s: float, sensing_radius: float,
                  area=None) -> list[tuple[str, object]]:
    """``(topic, message)`` of one step, in ``TOPICS`` order."""
    k = record["step"]
    header = _header(k, step_s)
    return [(TOPICS[0], pose_array(record["agents"], header)),
            (TOPICS[1], pose_array(record["targets"], header)),
            (TOPICS[2], markers(record, header, sensing_radius, area)),
            (TOPICS[3], step_values(k, step_s, row))]
