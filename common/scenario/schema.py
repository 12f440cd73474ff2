"""Scenario format: one TOML file loaded with ``tomllib`` into frozen dataclasses.

Every key carries its unit in its name (``_m``, ``_m_per_step``, ``_s``) or is unit-free.  Unknown
keys, wrong types, non-finite numbers and out-of-range values are rejected with a
``ScenarioError`` whose message names the file, the key and the value.  ``docs/scenarios.md``
documents every key; a test checks that the documentation and these dataclasses agree.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path

from covtrack.common.control import trajectories as tj
from covtrack.common.defaults import LEASE_MS
from covtrack.common.types import Point


class ScenarioError(ValueError):
    """A scenario that cannot be run; the message is one line naming file, key and value."""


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


@dataclass(frozen=True, slots=True)
class TargetSpec:
    formation: tj.Formation = field(default_factory=lambda: tj.Formation(kind="grid"))
    motion: tj.Motion = field(default_factory=lambda: tj.Motion(kind="static"))


@dataclass(frozen=True, slots=True, kw_only=True)
class FaultOverride:
    """Faults of some links; a key left out takes the value of the ``[faults]`` table."""

    loss: float | None = None
    latency_ms: float | None = None
    jitter_ms: float | None = None
    duplicate: float | None = None
    reorder: float | None = None


@dataclass(frozen=True, slots=True, kw_only=True)
class NodeFaults(FaultOverride):
    node: str  # "agent:3", "target:0" or "supervisor:0": every link to or from it


@dataclass(frozen=True, slots=True, kw_only=True)
class LinkFaultSpec(FaultOverride):
    src: str  # directed link src -> dst, e.g. "agent:1" -> "agent:2"
    dst: str


@dataclass(frozen=True, slots=True)
class FaultSpec:
    """Fault injection (``common.protocol.link``) and the crash policy; every link by default."""

    loss: float = 0.0  # probability a frame is lost
    latency_ms: float = 0.0  # [ms] fixed delay of every frame
    jitter_ms: float = 0.0  # [ms] extra uniform delay in [0, jitter_ms]
    duplicate: float = 0.0  # probability a frame arrives twice
    reorder: float = 0.0  # probability a frame is held back so later ones overtake it
    seed: int = 0
    nodes: tuple[NodeFaults, ...] = ()
    links: tuple[LinkFaultSpec, ...] = ()
    policy: str = "respawn"  # "respawn" | "drop": what the supervisor does with a lost process
    kill: tuple[str, ...] = ()  # e.g. "agent:3@step:10": SIGKILL it during that step
    chaos_kill_prob: float = 0.0  # per step: probability one random agent is killed (seeded)
    lease_ms: int = LEASE_MS  # [ms] Zenoh lease: a hung process is seen gone after about this
    max_attempts: int = 5  # attempts at one step before the run is aborted


@dataclass(frozen=True, slots=True)
class Scenario:
    run: RunSpec
    agents: AgentSpec
    tracking: TrackingSpec
    targets: TargetSpec | None
    source: str = "<memory>"
    faults: FaultSpec = field(default_factory=FaultSpec)

    @property
    def n_agents(self) -> int:
        return len(self.agents.positions)

    @property
    def n_targets(self) -> int:
        return 0 if self.targets is None else tj.count(self.targets.formation)


TABLES = {"run": RunSpec, "agents": AgentSpec, "tracking": TrackingSpec, "faults": FaultSpec}
TARGET_TABLES = {"formation": tj.Formation, "motion": tj.Motion}
REQUIRED_CHOICES = {"targets.formation.kind": tj.FORMATION_KINDS,
                    "targets.motion.kind": tj.MOTION_KINDS}


def load(path: str | Path, overrides: list[str] | None = None) -> Scenario:
    """Read, override (``key.path=value``), validate and build a scenario."""
    path = Path(path)
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ScenarioError(f"{path}: file not found") from None
    except OSError as exc:  # a directory, no permission, ...
        raise ScenarioError(f"{path}: cannot read the file: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{path}: not UTF-8 text (byte {exc.start})") from None
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML: {_one_line(exc)}") from None
    for item in overrides or []:
        apply_override(raw, item, str(path))
    return from_dict(raw, str(path))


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


def from_dict(raw: dict, src: str = "<memory>") -> Scenario:
    unknown = sorted(set(raw) - {*TABLES, "targets"})
    if unknown:
        raise ScenarioError(
            f"{src}: {unknown[0]}: unknown table or key (value {raw[unknown[0]]!r}); "
            f"the tables are {', '.join([*TABLES, 'targets'])}"
        )
    parts = {name: _build(cls, raw.get(name, {}), name, src) for name, cls in TABLES.items()}
    targets = None
    if "targets" in raw:
        t = _table(raw["targets"], "targets", src)
        bad = sorted(set(t) - set(TARGET_TABLES))
        if bad:
            raise ScenarioError(
                f"{src}: targets.{bad[0]}: unknown key (value {t[bad[0]]!r}); "
                f"[targets] holds the tables {', '.join(TARGET_TABLES)}"
            )
        sub = {n: _build(c, t.get(n, {}), f"targets.{n}", src) for n, c in TARGET_TABLES.items()}
        targets = TargetSpec(sub["formation"], sub["motion"])
    agents = _layout(parts["agents"], src)
    sc = Scenario(parts["run"], agents, parts["tracking"], targets, src, parts["faults"])
    from covtrack.common.scenario.validate import validate

    validate(sc)
    return sc


def _one_line(exc: Exception) -> str:
    return " ".join(str(exc).split())


def _table(value, key: str, src: str) -> dict:
    if not isinstance(value, dict):
        raise ScenarioError(f"{src}: {key}: expected a table, got {value!r}")
    return value


def _build(cls, table, prefix: str, src: str):
    table = _table(table, prefix, src)
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    for key in table:
        if key not in names:
            raise ScenarioError(f"{src}: {prefix}.{key}: unknown key (value {table[key]!r})")
    for f in dataclasses.fields(cls):
        no_default = f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
        if no_default and f.name not in table:
            choices = REQUIRED_CHOICES.get(f"{prefix}.{f.name}")
            hint = f" (one of {', '.join(choices)})" if choices else ""
            raise ScenarioError(f"{src}: {prefix}.{f.name}: required key is missing{hint}")
    kwargs = {k: _coerce(table[k], hints[k], f"{prefix}.{k}", src) for k in table}
    return cls(**kwargs)


def _coerce(value, hint, key: str, src: str):  # noqa: C901 - one branch per TOML type
    """Check ``value`` against the dataclass type ``hint`` and convert lists to tuples."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        inner = [a for a in args if a is not type(None)]
        return _coerce(value, inner[0], key, src)
    if hint is bool:
        if isinstance(value, bool):
            return value
    elif hint is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
    elif hint is float:
        if isinstance(value, int | float) and not isinstance(value, bool):
            if not math.isfinite(value):
                raise ScenarioError(f"{src}: {key}: must be a finite number, got {value!r}")
            return float(value)
    elif hint is str:
        if isinstance(value, str):
            return value
    elif origin is tuple:
        if isinstance(value, list | tuple):
            if len(args) == 2 and args[1] is Ellipsis:
                return tuple(_coerce(v, args[0], f"{key}[{n}]", src) for n, v in enumerate(value))
            if len(value) == len(args):
                return tuple(_coerce(v, a, f"{key}[{n}]", src) for n, (v, a) in
                             enumerate(zip(value, args, strict=True)))
            raise ScenarioError(f"{src}: {key}: expected {len(args)} values, got {value!r}")
    elif dataclasses.is_dataclass(hint):
        return _build(hint, value, key, src)
    else:  # pragma: no cover - a dataclass field of a type this loader does not know
        raise TypeError(f"unsupported field type {hint} for {key}")
    raise ScenarioError(f"{src}: {key}: expected {_type_name(hint)}, got {value!r}")


def _type_name(hint) -> str:
    if typing.get_origin(hint) is tuple:
        return "a list"
    return {bool: "true/false", int: "an integer", float: "a number", str: "a string"}.get(
        hint, str(hint)
    )


def _layout(a: AgentSpec, src: str) -> AgentSpec:
    """Fill ``positions`` from ``count`` (near-square grid) when no positions are given."""
    if a.positions:
        if a.count not in (0, len(a.positions)):
            raise ScenarioError(
                f"{src}: agents.count: {a.count} disagrees with {len(a.positions)} positions"
            )
        return dataclasses.replace(a, count=len(a.positions))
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
    out = {name: _plain(dataclasses.asdict(getattr(sc, name))) for name in TABLES}
    if sc.targets is not None:
        out["targets"] = {n: _plain(dataclasses.asdict(getattr(sc.targets, n)))
                          for n in TARGET_TABLES}
    return out


def _plain(v):
    if isinstance(v, dict):
        return {k: _plain(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_plain(x) for x in v]
    return v


def dumps(sc: Scenario) -> str:
    """TOML text of ``to_dict(sc)`` (None values are left out: they mean 'not set')."""
    lines = [f"# covtrack scenario, every default filled in (from {sc.source})"]
    _dump_tables(to_dict(sc), [], lines)
    return "\n".join(lines) + "\n"


def _dump_tables(d: dict, path: list[str], lines: list[str]) -> None:
    scalars = {k: v for k, v in d.items() if not isinstance(v, dict)}
    if path:
        lines.append(f"\n[{'.'.join(path)}]")
    for k, v in scalars.items():
        if v is not None:
            lines.append(f"{k} = {_toml_value(v)}")
    for k, v in d.items():
        if isinstance(v, dict):
            _dump_tables(v, [*path, k], lines)


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int | float):
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        items = (f"{k} = {_toml_value(x)}" for k, x in v.items() if x is not None)
        return "{" + ", ".join(items) + "}"
    raise TypeError(f"cannot write {v!r} as TOML")
