"""Semantic checks of a scenario: ranges, geometry, the processes named by faults, and the
initial communication graph.

Each failure is one ``ScenarioError`` line naming the file, the key and the value.  ``BOUNDS``
holds the allowed interval of every number (docs/scenarios.md's "allowed values" column shows
``Bound.text()``; ``tests/test_validation.py`` checks that the two agree).
"""

from __future__ import annotations

import dataclasses

from covtrack.common.control import trajectories as tj
from covtrack.common.control.tracking import INFORMATION, METHODS
from covtrack.common.geometry.mst import components, disk_graph
from covtrack.common.protocol.channel import DELIVERIES
from covtrack.common.protocol.faults import FAULT_FIELDS, parse_addr, parse_kill
from covtrack.common.scenario import schema as s
from covtrack.common.scenario.ros2_names import robot_topics
from covtrack.common.scenario.schema import Scenario, ScenarioError


def _num(x: float) -> str:
    """``1e6``, ``-1e6``, ``0``, ``0.5``, ``100000``: a bound as the docs write it."""
    if isinstance(x, int):
        return str(x)
    return f"{x:g}".replace("e+0", "e").replace("e+", "e")


@dataclasses.dataclass(frozen=True, slots=True)
class Bound:
    """The allowed values of one key, ``[low, high]`` or ``(low, high]``; for a list or a point,
    of every number in it."""

    low: float
    high: float
    low_open: bool = False

    def text(self) -> str:
        return f"{'(' if self.low_open else '['}{_num(self.low)}, {_num(self.high)}]"

    def problem(self, v: float, high_only: bool = False) -> str | None:
        """What is wrong with ``v`` (None: nothing)."""
        if not high_only and self.low_open and not v > self.low:
            return f"must be > {_num(self.low)}"
        if not high_only and not self.low_open and v < self.low:
            return f"must be >= {_num(self.low)}"
        if v > self.high:
            return f"must be <= {_num(self.high)}"
        return None


_L = s.MAX_LENGTH_M
_POS, _NONNEG, _COORD = Bound(0, _L, True), Bound(0, _L), Bound(-_L, _L)
BOUNDS: dict[str, dict[str, Bound]] = {
    "run": {"steps": Bound(1, s.MAX_STEPS), "seed": Bound(0, s.MAX_SEED)},
    "agents": {"positions": _COORD, "count": Bound(0, s.MAX_AGENTS),
               "layout_spacing_m": _POS, "layout_origin": _COORD, "sensing_radius_m": _POS,
               "comm_radius_m": _POS, "link_radius_m": _NONNEG, "safety_radius_m": _NONNEG,
               "goal_tolerance_m": _POS, "max_speed_m_per_s": _POS,
               "max_turn_rad_per_s": Bound(0, 1e3, True), "dt_s": Bound(0, s.MAX_DT_S, True),
               "noise_std_m": _NONNEG},
    "tracking": {"area": _COORD, "density_sigma2": Bound(0, s.MAX_SIGMA2, True)},
    "faults": {"seed": Bound(-s.MAX_SEED - 1, s.MAX_SEED), "chaos_kill_prob": Bound(0, 1),
               "lease_ms": Bound(100, s.MAX_LEASE_MS), "max_attempts": Bound(1, s.MAX_ATTEMPTS),
               "deadline_ms": Bound(0, s.MAX_LEASE_MS), "max_age_steps": Bound(0, s.MAX_STEPS)},
    "ros2": {"step_s": Bound(0, s.MAX_DT_S, True), "odom_timeout_s": Bound(0, s.MAX_DT_S, True)},
    "targets.formation": {"rows": Bound(1, s.MAX_TARGETS), "cols": Bound(1, s.MAX_TARGETS),
                          "spacing_m": _POS, "center": _COORD, "points": _COORD},
    "targets.motion": {**dict.fromkeys(("velocity_m_per_step", "speed_m_per_step", "turn_x_m",
                                        "turn_center_y_m", "direction", "half_length_m",
                                        "amplitude_m", "waypoints"), _COORD),
                       "stop_after_steps": Bound(0, s.MAX_STEPS)},
}


def _numbers(v):
    """The numbers of a value: itself, or those of a list of numbers or of points."""
    if isinstance(v, tuple | list):
        for x in v:
            yield from _numbers(x)
    elif isinstance(v, int | float) and not isinstance(v, bool):
        yield v


def check_bounds(obj, table: str, src: str, high_only: bool = False) -> None:
    """Every key of ``BOUNDS[table]`` of the dataclass ``obj`` (None: not set, not checked)."""
    for name, bound in BOUNDS[table].items():
        value = getattr(obj, name)
        if value is None:
            continue
        items = list(enumerate(value)) if isinstance(value, tuple) else [(None, value)]
        for n, item in items:
            for x in _numbers(item):
                problem = bound.problem(x, high_only)
                if problem is not None:
                    where = f"{table}.{name}" + ("" if n is None else f"[{n}]")
                    shown = list(item) if isinstance(item, tuple) else item
                    raise ScenarioError(f"{src}: {where}: {problem}, got {shown}")


def validate(sc: Scenario, *, check_layout: bool = True) -> None:
    src = sc.source
    _check_run(sc, src)
    _check_agents(sc, src)
    _check_tracking(sc, src)
    if sc.targets is not None:
        _check_targets(sc.targets, src)
    _check_faults(sc, src)
    _check_ros2(sc, src)
    if check_layout:
        _check_connected(sc, src)


def _check_targets(t, src: str) -> None:
    """Upper bounds first (a 10⁶ × 10⁶ grid is not laid out), then ``trajectories.validate``."""
    check_bounds(t.formation, "targets.formation", src, high_only=True)
    check_bounds(t.motion, "targets.motion", src, high_only=True)
    try:
        n = tj.count(t.formation)
        if n > s.MAX_TARGETS:
            raise ScenarioError(f"{src}: targets.formation: at most {s.MAX_TARGETS} targets, "
                                f"got {n} ({t.formation.kind})")
        tj.validate(t.formation, t.motion)
    except ValueError as exc:
        if isinstance(exc, ScenarioError):
            raise
        raise ScenarioError(f"{src}: {_targets_message(exc)}") from None
    check_bounds(t.formation, "targets.formation", src)
    check_bounds(t.motion, "targets.motion", src)


def _check_fault_fields(obj, prefix: str, src: str) -> None:
    """The ranges of ``FAULT_FIELDS`` (None: an override that leaves the key out)."""
    for fld in FAULT_FIELDS:
        v = getattr(obj, fld.name)
        if v is not None and not fld.allows(v):
            raise ScenarioError(f"{src}: {prefix}{fld.name}: must be in {fld.range_text()}, "
                                f"got {v}")


def _check_faults(sc: Scenario, src: str) -> None:
    f = sc.faults
    check_bounds(f, "faults", src)
    _check_fault_fields(f, "faults.", src)
    for n, node in enumerate(f.nodes):
        _check_fault_fields(node, f"faults.nodes[{n}].", src)
        _check_addr(sc, node.node, f"faults.nodes[{n}].node", src)
    for n, link in enumerate(f.links):
        _check_fault_fields(link, f"faults.links[{n}].", src)
        _check_addr(sc, link.src, f"faults.links[{n}].src", src)
        _check_addr(sc, link.dst, f"faults.links[{n}].dst", src)
    for n, item in enumerate(f.kill):
        _check_kill(sc, item, f"faults.kill[{n}]", src)
    if f.policy not in ("respawn", "drop"):
        raise ScenarioError(f"{src}: faults.policy: must be respawn or drop, got {f.policy!r}")
    if f.delivery not in DELIVERIES:
        raise ScenarioError(f"{src}: faults.delivery: must be reliable or best-effort, "
                            f"got {f.delivery!r}")


RANGES = ("localhost", "subnet")


def _check_ros2(sc: Scenario, src: str) -> None:
    """``[ros2]``: the numbers, the discovery range, robots of existing agents named by ROS 2's
    rules, each agent and each name at most once."""
    r = sc.ros2
    check_bounds(r, "ros2", src)
    if r.range not in RANGES:
        raise ScenarioError(f"{src}: ros2.range: must be localhost or subnet, got {r.range!r}")
    agents, names = set(), set()
    for n, robot in enumerate(r.robots):
        key = f"ros2.robots[{n}]"
        if not 0 <= robot.agent < sc.n_agents:
            raise ScenarioError(f"{src}: {key}.agent: no such agent: the scenario has "
                                f"{sc.n_agents} (ids 0 to {sc.n_agents - 1}), got {robot.agent}")
        try:
            robot_topics(robot.name, f"{key}.name")
        except ValueError as exc:
            raise ScenarioError(f"{src}: {exc}") from None
        if robot.agent in agents or robot.name.strip("/") in names:
            raise ScenarioError(f"{src}: {key}: agent {robot.agent} or robot {robot.name!r} "
                                "is named twice")
        agents.add(robot.agent)
        names.add(robot.name.strip("/"))


def _check_addr(sc: Scenario, text: str, key: str, src: str) -> tuple[str, int]:
    """``kind:id`` naming a process of this scenario (ids from 0; one supervisor, id 0)."""
    kind, pid = _parse(parse_addr, text, key, src)
    n = {"agent": sc.n_agents, "target": sc.n_targets}.get(kind, 1)
    if pid >= n:
        have = f"ids 0 to {n - 1}" if n else "none"
        raise ScenarioError(f"{src}: {key}: no such process: the scenario has {n} {kind}"
                            f"{'s' if n != 1 else ''} ({have}), got {text!r}")
    return kind, pid


def _check_kill(sc: Scenario, text: str, key: str, src: str) -> None:
    """``kind:id@step:k``: an agent or target of the scenario, during one of its steps."""
    _parse(parse_kill, text, key, src)
    who, _, when = text.partition("@")
    kind, _pid = _check_addr(sc, who, key, src)
    if kind == "supervisor":
        raise ScenarioError(f"{src}: {key}: the supervisor cannot be killed (it holds the "
                            f"barrier; covtrack resume covers its death), got {text!r}")
    step = parse_kill(text)[1]
    if step >= sc.run.steps:
        raise ScenarioError(f"{src}: {key}: step {step} is not a step of the run (steps 0 to "
                            f"{sc.run.steps - 1}), got {text!r}")


def _parse(fn, text: str, key: str, src: str):
    try:
        return fn(text)
    except ValueError as exc:
        raise ScenarioError(f"{src}: {key}: {exc}") from None


def _targets_message(exc: ValueError) -> str:
    """``formation.rows must be ..., got 0`` -> ``targets.formation.rows: must be ..., got 0``."""
    name, sep, rest = str(exc).partition(" must ")
    if not sep or " " in name:
        return f"targets: {exc}"
    return f"targets.{name}: must {rest}"


def _check_run(sc: Scenario, src: str) -> None:
    check_bounds(sc.run, "run", src)
    if not sc.run.name or not all(c.isalnum() or c in "-_" for c in sc.run.name):
        raise ScenarioError(f"{src}: run.name: letters, digits, - and _ only, got {sc.run.name!r}")


def _check_agents(sc: Scenario, src: str) -> None:
    a = sc.agents
    check_bounds(a, "agents", src)
    if len(a.positions) > s.MAX_AGENTS:
        raise ScenarioError(f"{src}: agents.positions: at most {s.MAX_AGENTS} agents, "
                            f"got {len(a.positions)}")
    if a.kinematics not in ("integrator", "unicycle"):
        raise ScenarioError(
            f"{src}: agents.kinematics: must be integrator or unicycle, got {a.kinematics!r}"
        )
    if a.link_radius_m > 0.5 * a.comm_radius_m:
        raise ScenarioError(
            f"{src}: agents.link_radius_m: must be <= comm_radius_m / 2 = "
            f"{0.5 * a.comm_radius_m} to keep links, got {a.link_radius_m}"
        )
    seen: dict[tuple[float, float], int] = {}
    for i, p in enumerate(a.positions):
        if p in seen:
            raise ScenarioError(
                f"{src}: agents.positions[{i}]: agent {i} coincides with agent {seen[p]} at "
                f"{list(p)}"
            )
        seen[p] = i


def _check_tracking(sc: Scenario, src: str) -> None:
    t = sc.tracking
    if t.method not in METHODS:
        raise ScenarioError(f"{src}: tracking.method: must be one of {METHODS}, got {t.method!r}")
    if t.information not in INFORMATION:
        raise ScenarioError(f"{src}: tracking.information: must be one of {INFORMATION}, got "
                            f"{t.information!r}")
    check_bounds(t, "tracking", src)
    if t.area is not None:  # checked even where unused (boundaries), to catch typos
        x0, x1, y0, y1 = t.area
        if not (x0 < x1 and y0 < y1):
            raise ScenarioError(f"{src}: tracking.area: need xmin < xmax and ymin < ymax, "
                                f"got {list(t.area)}")
    if t.method == "boundaries":
        return
    if t.area is None:
        raise ScenarioError(
            f"{src}: tracking.area: required for method {t.method!r} (got none), "
            "e.g. area = [xmin, xmax, ymin, ymax]"
        )
    x0, x1, y0, y1 = t.area
    for i, (x, y) in enumerate(sc.agents.positions):
        if not (x0 <= x <= x1 and y0 <= y <= y1):
            raise ScenarioError(
                f"{src}: agents.positions[{i}]: {[x, y]} lies outside tracking.area {list(t.area)}"
            )
    if t.method == "importance" and sc.targets is None:
        raise ScenarioError(f"{src}: targets: method 'importance' needs targets")


def _check_connected(sc: Scenario, src: str) -> None:
    pos = dict(enumerate(sc.agents.positions))
    comps = components(disk_graph(pos, sc.agents.comm_radius_m))
    if len(comps) > 1:
        shown = "; ".join("{" + ", ".join(map(str, c)) + "}" for c in comps[:6])
        more = "" if len(comps) <= 6 else f"; … {len(comps) - 6} more"
        raise ScenarioError(
            f"{src}: agents.positions: the initial communication graph (r = "
            f"{sc.agents.comm_radius_m} m) is disconnected: {len(comps)} components {shown}{more}"
        )
