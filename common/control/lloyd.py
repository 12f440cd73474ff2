"""The building blocks of one agent's step of Lloyd_MSTConnCtrl (paper Algorithm 2).

``common.control.pipeline`` composes them into the per-agent step that both every agent process
(distributed mode) and the centralised simulator run, so both produce the same numbers:

1. ``heard_within``: the radio model — an agent uses another agent's message only within r.
2. ``coverage``: Cao's neighbours and W_i = V_i ∩ B(p_i, s) ∩ Q, then its centroid C_i
   (constant density, or importance functions around the targets).
3. ``next_position``: the Ando motion limit with the tree neighbours, then the kinematics.

Localisation noise (paper Sec. 7, ArUco markers): agent i believes it is at p_i + n_i(k), with
n_i(k) ~ N(0, σ²I) drawn from ``numpy.random.default_rng([seed, k, i])`` — the same draw in every
process.  It beacons and computes with that belief; an integrator reaches its goal exactly.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from covtrack.common.control.motion import Unicycle, drive_unicycle, goal_position
from covtrack.common.control.tracking import effective_sensing_radius
from covtrack.common.geometry.density import centroid, gaussian_moments, uniform_moments
from covtrack.common.geometry.voronoi import Cell, limited_cell, outline
from covtrack.common.protocol.channel import Channel
from covtrack.common.scenario.schema import Scenario, link_radius
from covtrack.common.types import Point

Rect = tuple[float, float, float, float]


@dataclass(frozen=True, slots=True)
class Params:
    """What an agent needs to know of the scenario to run a step."""

    sensing_radius: float  # s actually used (reduced to r/2 if r < 2s)
    comm_radius: float
    link_radius: float
    method: str
    area: Rect | None
    sigma2: float
    safety_radius: float
    noise_std: float
    seed: int
    unicycle: Unicycle | None
    sensing_reduced: bool
    information: str = "service"  # "service" | "network" (common.control.knowledge)
    channel: Channel | None = None  # best-effort data plane (None: reliable delivery)

    @classmethod
    def from_scenario(cls, sc: Scenario) -> Params:
        a = sc.agents
        s, reduced = effective_sensing_radius(a.sensing_radius_m, a.comm_radius_m)
        uni = None
        if a.kinematics == "unicycle":
            uni = Unicycle(a.goal_tolerance_m, a.max_speed_m_per_s, a.max_turn_rad_per_s, a.dt_s)
        return cls(s, a.comm_radius_m, link_radius(sc), sc.tracking.method, sc.tracking.area,
                   sc.tracking.density_sigma2, a.safety_radius_m, a.noise_std_m, sc.run.seed,
                   uni, reduced, sc.tracking.information, Channel.from_spec(sc.faults))


@dataclass(frozen=True, slots=True)
class Coverage:
    cell: Cell
    centroid: Point
    shape: tuple[Point, ...] | None = None  # outline(cell), when made with the cell (batch)

    @property
    def voronoi(self) -> tuple[int, ...]:
        return self.cell.neighbours

    def outline(self) -> list[Point]:
        return outline(self.cell) if self.shape is None else list(self.shape)


def believed_position(p: Point, params: Params, step: int, agent_id: int) -> Point:
    """Where agent i believes it is at step k (its true position when there is no noise)."""
    if params.noise_std <= 0.0:
        return p
    n = np.random.default_rng([params.seed, step, agent_id]).normal(0.0, params.noise_std, 2)
    return (p[0] + float(n[0]), p[1] + float(n[1]))


def heard_within(p: Point, beacons: Iterable[tuple[int, Point]], r: float):
    """The beacons the radio delivers: senders within r of p, sorted by id."""
    return sorted((j, q) for j, q in beacons if math.hypot(q[0] - p[0], q[1] - p[1]) <= r)


def uses_network(params: Params) -> bool:
    """Do the agents gather Q(k) and the targets themselves over the tree (the network
    information model)?  Plain coverage (``static``) needs neither."""
    return params.information == "network" and params.method != "static"


def region_for(method: str, area: Rect | None, rect: Rect | None) -> Rect | None:
    """Q used by an agent: the rectangle (boundary agents only), or the fixed area."""
    return rect if method == "boundaries" else area


def coverage(p: Point, heard, q: Rect | None, targets: list[Point], params: Params) -> Coverage:
    """Cao's neighbours, the coverage region and its centroid for the agent at p."""
    cell = limited_cell(p, params.sensing_radius, heard, q, params.safety_radius)
    if params.method == "importance":
        m = gaussian_moments(cell, targets, params.sigma2)
    else:
        m = uniform_moments(cell.pieces, params.sensing_radius)
    return Coverage(cell, centroid(cell, m))


def coverages(beliefs: list[Point], pairs, qs: list[Rect | None], targets: list[list[Point]],
              params: Params) -> list[Coverage]:
    """``coverage`` of many agents at once, the same numbers (``batch_fan.limited_cells``).

    ``pairs``: who knows whom (``batch_fan.known_pairs`` or ``pairs.RadioPairs.cell_pairs``);
    ``qs``, ``targets``: each agent's Q and the targets it uses.  Imported here: only the
    centralised step of a large team uses it, never an agent process.
    """
    from covtrack.common.geometry.batch_fan import limited_cells

    importance = params.method == "importance"  # reads every cell's pieces: made at once
    cells, cents, shapes = limited_cells(beliefs, params.sensing_radius, qs, pairs,
                                         params.safety_radius, deferred=not importance)
    if importance:
        cents = [centroid(c, gaussian_moments(c, list(t), params.sigma2))
                 for c, t in zip(cells, targets, strict=True)]
    return list(map(Coverage, cells, cents, shapes))


def next_position(
    p_true: Point, p_belief: Point, c: Point, partners: list[Point], heading: float,
    params: Params,
) -> tuple[Point, Point, float]:
    """(goal p_i(k+1) as commanded, position reached, heading) after the motion limit."""
    goal = goal_position(p_belief, c, partners, params.link_radius)
    if params.unicycle is None:
        return goal, goal, heading
    reached, heading = drive_unicycle(p_true, heading, goal, params.unicycle)
    return goal, reached, heading
