"""Scenario format: one TOML file loaded with ``tomllib`` into frozen dataclasses.

Every key carries its unit in its name (``_m``, ``_m_per_step``, ``_s``) or is unit-free.  Unknown
keys, wrong types and non-finite numbers are rejected by ``common.scenario.tables.Reader`` (the
one TOML validator, shared with sweep files), out-of-range values by
``common.scenario.validate``: a ``ScenarioError`` whose message names the file, key and value.
``docs/scenarios.md`` documents every key; a test checks that the documentation and these
dataclasses agree.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from covtrack.common.control import trajectories as tj
from covtrack.common.defaults import LEASE_MS
from covtrack.common.protocol.faults import fault_dataclass
from covtrack.common.scenario.tables import (  # ScenarioError is also imported from here
    Reader,
    ScenarioError,
    dump_toml,
    plain,
    read_toml,
)
from covtrack.common.types import Point

# Upper bounds of the scenario's numbers (``common.scenario.validate.BOUNDS`` applies them,
# docs/scenarios.md documents them): far beyond any robot lab, far below float overflow (a length
# squared stays < 1e300) and small enough that a run stays a run, not a week.
MAX_LENGTH_M = 1e6  # every length and every coordinate [m]
MAX_STEPS = 100_000  # run.steps, targets.motion.stop_after_steps
MAX_AGENTS = 1000  # agents in a scenario (a local distributed run has its own cap, see preflight)
MAX_TARGETS = 1000  # targets of a formation
MAX_SEED = 2**63 - 1  # seeds: TOML's largest integer
MAX_LEASE_MS = 3_600_000  # faults.lease_ms: one hour
MAX_ATTEMPTS = 100  # faults.max_attempts
MAX_DT_S = 3600.0  # agents.dt_s
MAX_SIGMA2 = 1e12  # tracking.density_sigma2 [m²]: (MAX_LENGTH_M)²


@dataclass(frozen=True, slots=True)
class RunSpec:
    name: str = "run"
    steps: int = 60
    seed: int = 0


@dataclass(frozen=True, slots=True)
class AgentSpec:
    positions: tuple[Point, ...] = ()  # [m] initial positions; or count + layout_* below
    count: int = 0  # with positions empty: agents on a near-square grid
    layout_spacing_m: float = 2.0
    layout_origin: Point = (0.0, 0.0)  # [m] lower-left agent of the grid layout
    sensing_radius_m: float = 3.0
    comm_radius_m: float = 6.0
    link_radius_m: float = 0.0  # 0 means comm_radius_m / 2 (Ando's limit)
    safety_radius_m: float = 0.0
    kinematics: str = "integrator"  # "integrator" | "unicycle"
    goal_tolerance_m: float = 0.065
    max_speed_m_per_s: float = 0.1
    max_turn_rad_per_s: float = 1.5
    dt_s: float = 0.1
    noise_std_m: float = 0.0  # Gaussian localisation noise, seeded by run.seed


@dataclass(frozen=True, slots=True)
class TrackingSpec:
    method: str = "boundaries"  # "boundaries" | "importance" | "static"
    area: tuple[float, float, float, float] | None = None  # [m] xmin, xmax, ymin, ymax
    density_sigma2: float = 0.5  # [m²] φ = Σ exp(−|q−o|²/(2σ²)); 0.5 is the paper's e^{−|q−o|²}
    information: str = "service"  # "service" (Q(k) and targets from the supervisor) | "network"


@dataclass(frozen=True, slots=True)
class TargetSpec:
    formation: tj.Formation = field(default_factory=lambda: tj.Formation(kind="grid"))
    motion: tj.Motion = field(default_factory=lambda: tj.Motion(kind="static"))


_FaultFields = fault_dataclass(
    "_FaultFields", __name__, doc="The fault fields of ``FAULT_FIELDS``, 0.0 meaning none.")
FaultOverride = fault_dataclass(
    "FaultOverride", __name__, default=None, kw_only=True,
    doc="Faults of some links; a key left out takes the value of the ``[faults]`` table.")


@dataclass(frozen=True, slots=True, kw_only=True)
class NodeFaults(FaultOverride):
    node: str  # "agent:3", "target:0" or "supervisor:0": every link to or from it


@dataclass(frozen=True, slots=True, kw_only=True)
class LinkFaultSpec(FaultOverride):
    src: str  # directed link src -> dst, e.g. "agent:1" -> "agent:2"
    dst: str


@dataclass(frozen=True, slots=True)
class FaultSpec(_FaultFields):
    """Fault injection and the crash policy; every link by default.

    The first fields are those of ``common.protocol.faults.FAULT_FIELDS`` (loss, latency_ms,
    jitter_ms, duplicate, reorder: their units, ranges and meanings are defined there).
    """

    seed: int = 0
    nodes: tuple[NodeFaults, ...] = ()
    links: tuple[LinkFaultSpec, ...] = ()
    policy: str = "respawn"  # "respawn" | "drop": what the supervisor does with a lost process
    kill: tuple[str, ...] = ()  # e.g. "agent:3@step:10": SIGKILL it during that step
    chaos_kill_prob: float = 0.0  # per step: probability one random agent is killed (seeded)
    lease_ms: int = LEASE_MS  # [ms] Zenoh lease: a hung process is seen gone after about this
    max_attempts: int = 5  # attempts at one step before the run is aborted
    # the data plane (common.protocol.channel): "reliable" (every message arrives) | "best-effort"
    delivery: str = "reliable"
    deadline_ms: float = 0.0  # [ms] best effort: a message whose drawn latency exceeds it is late
    max_age_steps: int = 0  # best effort: reuse a missing message's last copy this old; 0 = never


@dataclass(frozen=True, slots=True)
class RobotSpec:
    """One agent in the loop: agent ``agent`` drives the ROS 2 robot ``name`` (docs/ros2.md)."""

    agent: int
    name: str


@dataclass(frozen=True, slots=True)
class Ros2Spec:
    """ROS 2 on the wire (docs/ros2.md): the mirror's step time, discovery, robots in the loop."""

    step_s: float = 1.0  # [s] the period one step stands for: step k is stamped k * step_s
    range: str = "localhost"  # "localhost" | "subnet": how far DDS discovery reaches
    odom_timeout_s: float = 5.0  # [s] an agent in the loop waits this long for odometry
    robots: tuple[RobotSpec, ...] = ()


@dataclass(frozen=True, slots=True)
class Scenario:
    run: RunSpec
    agents: AgentSpec
    tracking: TrackingSpec
    targets: TargetSpec | None
    source: str = "<memory>"
    faults: FaultSpec = field(default_factory=FaultSpec)
    ros2: Ros2Spec = field(default_factory=Ros2Spec)

    @property
    def n_agents(self) -> int:
        return len(self.agents.positions)

    @property
    def n_targets(self) -> int:
        return 0 if self.targets is None else tj.count(self.targets.formation)


TABLES = {"run": RunSpec, "agents": AgentSpec, "tracking": TrackingSpec, "faults": FaultSpec,
          "ros2": Ros2Spec}
OPTIONAL_TABLES = {"ros2": Ros2Spec()}
"""Tables that ``to_dict`` leaves out when they hold their defaults (a run's scenario.toml
without ROS 2 is what it was before the table existed)."""
TARGET_TABLES = {"formation": tj.Formation, "motion": tj.Motion}
REQUIRED_CHOICES = {"targets.formation.kind": tj.FORMATION_KINDS,
                    "targets.motion.kind": tj.MOTION_KINDS}


@dataclass(frozen=True, slots=True)
class _File:
    """The top level of a scenario file: a missing table takes its defaults (``Reader.build``)."""

    run: RunSpec
    agents: AgentSpec
    tracking: TrackingSpec
    faults: FaultSpec
    targets: TargetSpec | None = None
    ros2: Ros2Spec = field(default_factory=Ros2Spec)


def load(path: str | Path, overrides: list[str] | None = None, *,
         check_layout: bool = True) -> Scenario:
    """Read, override (``key.path=value``), validate and build a scenario.

    ``check_layout=False`` (the robot processes) skips the one check that is the supervisor's:
    that the start layout's r-disk graph is connected (above 64 agents it is built with
    scipy's k-d tree, ~0.3 s and ~25 MB in every robot that would import it)."""
    raw = read_toml(path)
    for item in overrides or []:
        apply_override(raw, item, str(path))
    return from_dict(raw, str(path), check_layout=check_layout)


def apply_override(raw: dict, item: str, src: str) -> None:
    """``a.b=value``: value parsed as TOML (a bare word is taken as a string)."""
    key, sep, text = item.partition("=")
    parts = [part.strip() for part in key.split(".")]
    if not sep or not all(parts):
        raise ScenarioError(f"{src}: --set {item!r}: expected key.path=value")
    try:
        value = tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        value = text
    node = raw
    for n, part in enumerate(parts[:-1]):
        node = node.setdefault(part, {})
        if not isinstance(node, dict):
            where = ".".join(parts[: n + 1])
            raise ScenarioError(
                f"{src}: --set {item!r}: {where} is not a table (its value is {node!r})"
            )
    node[parts[-1]] = value


def from_dict(raw: dict, src: str = "<memory>", *, check_layout: bool = True) -> Scenario:
    """Check and convert the TOML data ``raw`` (``common.scenario.tables``), lay out the agents
    and run the semantic checks (``common.scenario.validate``)."""
    f = Reader(src, REQUIRED_CHOICES).build(_File, raw)
    sc = Scenario(f.run, _layout(f.agents, src), f.tracking, f.targets, src, f.faults, f.ros2)
    from covtrack.common.scenario.validate import validate

    validate(sc, check_layout=check_layout)
    return sc


def _layout(a: AgentSpec, src: str) -> AgentSpec:
    """Fill ``positions`` from ``count`` (near-square grid) when no positions are given."""
    if a.positions:
        if a.count not in (0, len(a.positions)):
            raise ScenarioError(
                f"{src}: agents.count: {a.count} disagrees with {len(a.positions)} positions"
            )
        return dataclasses.replace(a, count=len(a.positions))
    if a.count > MAX_AGENTS:  # before laying out 10⁹ points
        raise ScenarioError(f"{src}: agents.count: must be <= {MAX_AGENTS}, got {a.count}")
    if a.count < 1:
        raise ScenarioError(
            f"{src}: agents.positions: at least 1 agent is needed (got none, count = {a.count})"
        )
    cols = math.ceil(math.sqrt(a.count))
    ox, oy = a.layout_origin
    h = a.layout_spacing_m
    pts = tuple((ox + h * (n % cols), oy + h * (n // cols)) for n in range(a.count))
    return dataclasses.replace(a, positions=pts)


def link_radius(sc: Scenario) -> float:
    return sc.agents.link_radius_m or 0.5 * sc.agents.comm_radius_m


def to_dict(sc: Scenario) -> dict:
    """The scenario with every default filled in (what ``scenario.toml`` records), as plain TOML
    data (tables, lists, scalars; None for 'not set'): ``from_dict(to_dict(sc), sc.source) == sc``.
    """
    out = {name: plain(dataclasses.asdict(getattr(sc, name))) for name in TABLES
           if OPTIONAL_TABLES.get(name) != getattr(sc, name)}
    if sc.targets is not None:
        out["targets"] = {n: plain(dataclasses.asdict(getattr(sc.targets, n)))
                          for n in TARGET_TABLES}
    return out


def dumps(sc: Scenario) -> str:
    """TOML text of ``to_dict(sc)`` (None values are left out: they mean 'not set')."""
    return dump_toml(to_dict(sc), f"covtrack scenario, every default filled in (from {sc.source})")
