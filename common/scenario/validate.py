"""Semantic checks of a scenario: ranges, geometry, and the initial communication graph.

Each failure is one ``ScenarioError`` line naming the file, the key and the value.
"""

from __future__ import annotations

from covtrack.common.control import trajectories as tj
from covtrack.common.control.tracking import METHODS
from covtrack.common.geometry.mst import components, disk_graph
from covtrack.common.protocol.faults import FAULT_FIELDS, parse_addr, parse_kill
from covtrack.common.scenario.schema import Scenario, ScenarioError

_POSITIVE = ("sensing_radius_m", "comm_radius_m", "goal_tolerance_m", "max_speed_m_per_s",
             "max_turn_rad_per_s", "dt_s", "layout_spacing_m")
_NON_NEGATIVE = ("link_radius_m", "safety_radius_m", "noise_std_m")


def validate(sc: Scenario) -> None:
    src = sc.source
    _check_run(sc, src)
    _check_agents(sc, src)
    _check_tracking(sc, src)
    if sc.targets is not None:
        try:
            tj.validate(sc.targets.formation, sc.targets.motion)
        except ValueError as exc:
            raise ScenarioError(f"{src}: {_targets_message(exc)}") from None
    _check_faults(sc, src)
    _check_connected(sc, src)


def _check_fault_fields(obj, prefix: str, src: str) -> None:
    """The ranges of ``FAULT_FIELDS`` (None: an override that leaves the key out)."""
    for fld in FAULT_FIELDS:
        v = getattr(obj, fld.name)
        if v is not None and not fld.allows(v):
            raise ScenarioError(f"{src}: {prefix}{fld.name}: must be in {fld.range_text()}, "
                                f"got {v}")


def _check_faults(sc: Scenario, src: str) -> None:
    f = sc.faults
    _check_fault_fields(f, "faults.", src)
    for n, node in enumerate(f.nodes):
        _check_fault_fields(node, f"faults.nodes[{n}].", src)
        _parse(parse_addr, node.node, f"faults.nodes[{n}].node", src)
    for n, link in enumerate(f.links):
        _check_fault_fields(link, f"faults.links[{n}].", src)
        _parse(parse_addr, link.src, f"faults.links[{n}].src", src)
        _parse(parse_addr, link.dst, f"faults.links[{n}].dst", src)
    for n, item in enumerate(f.kill):
        _parse(parse_kill, item, f"faults.kill[{n}]", src)
    if f.policy not in ("respawn", "drop"):
        raise ScenarioError(f"{src}: faults.policy: must be respawn or drop, got {f.policy!r}")
    if not 0.0 <= f.chaos_kill_prob <= 1.0:
        raise ScenarioError(f"{src}: faults.chaos_kill_prob: must be in [0, 1], "
                            f"got {f.chaos_kill_prob}")
    if f.lease_ms < 100:
        raise ScenarioError(f"{src}: faults.lease_ms: must be >= 100, got {f.lease_ms}")
    if f.max_attempts < 1:
        raise ScenarioError(f"{src}: faults.max_attempts: must be >= 1, got {f.max_attempts}")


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
    if sc.run.steps < 1:
        raise ScenarioError(f"{src}: run.steps: must be >= 1, got {sc.run.steps}")
    if sc.run.seed < 0:
        raise ScenarioError(f"{src}: run.seed: must be >= 0, got {sc.run.seed}")
    if not sc.run.name or not all(c.isalnum() or c in "-_" for c in sc.run.name):
        raise ScenarioError(f"{src}: run.name: letters, digits, - and _ only, got {sc.run.name!r}")


def _check_agents(sc: Scenario, src: str) -> None:
    a = sc.agents
    for key in _POSITIVE:
        v = getattr(a, key)
        if not v > 0:
            raise ScenarioError(f"{src}: agents.{key}: must be > 0, got {v}")
    for key in _NON_NEGATIVE:
        v = getattr(a, key)
        if v < 0:
            raise ScenarioError(f"{src}: agents.{key}: must be >= 0, got {v}")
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
    if not t.density_sigma2 > 0:
        raise ScenarioError(f"{src}: tracking.density_sigma2: must be > 0, got {t.density_sigma2}")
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
