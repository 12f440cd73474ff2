"""The message kinds of covtrack: one frozen, slotted dataclass per message on the wire.

``KIND`` is a message's tag; ``AGENT_IDS`` / ``TARGET_IDS`` name the fields holding agent and
target ids (``messages.decode`` checks them against the team sizes).  Constructing a message
validates and normalises its fields with the converters of ``common.protocol.fields`` (numpy
scalars and arrays become Python ints, floats and tuples), so an invalid message cannot be built.
The registry and the msgpack encoding are in ``common.protocol.messages``, which re-exports every
name defined here.
"""

from dataclasses import dataclass, field
from math import isfinite
from typing import Any, ClassVar

from covtrack.common.protocol.fields import (
    INT_MAX,
    MAX_REASON_CHARS,
    GhsBody,
    Point,
    _body,
    _bool,
    _counters,
    _float,
    _ids,
    _int,
    _point,
    _points,
    _seq,
    _set,
    _text,
)


@dataclass(frozen=True, slots=True)
class StepPrepare:
    """Supervisor -> each target: publish your position for step ``step``.

    ``live``: the live agents, which receive TargetPos too (importance functions); empty in the
    network information model (the agents within radio range come in ``TargetRange``).
    """

    KIND: ClassVar[str] = "StepPrepare"
    AGENT_IDS: ClassVar[tuple[str, ...]] = ("live",)
    step: int
    live: tuple[int, ...] = ()

    def __post_init__(self) -> None:
        _set(self, "step", _int(self.step, "step"))
        _set(self, "live", _ids(self.live, "live"))


@dataclass(frozen=True, slots=True)
class TargetPos:
    """Target -> all: position of target ``target_id`` at step ``step``."""

    KIND: ClassVar[str] = "TargetPos"
    TARGET_IDS: ClassVar[tuple[str, ...]] = ("target_id",)
    step: int
    target_id: int
    pos: Point

    def __post_init__(self) -> None:
        _set(self, "step", _int(self.step, "step"))
        _set(self, "target_id", _int(self.target_id, "target_id"))
        _set(self, "pos", _point(self.pos, "pos"))


@dataclass(frozen=True, slots=True)
class StepStart:
    """Supervisor -> each agent: step ``step`` begins; ``boundary`` is a subset of ``live``.

    ``live``: the live agents (service model); in the network information model only this
    agent and its ``in_range`` (no roster beyond the radio, ``common.protocol.dissemination``).

    ``in_range``: the live agents the radio medium links this agent with at this step
    (``common.protocol.medium``, a superset of those within r), to which it sends its beacon and
    whose beacons it waits for; a subset of ``live``, so each agent gets its own StepStart.
    ``pose``: ``(x, y, heading)`` of this agent at the start of the step, as the world (the
    robot's localisation) has it: the goal and heading of its last ``Done``.  A process that
    (re)joined after a loss (respawned, restarted by a restart policy, replaced by a new process
    the router did not see go) so starts from where the robot stands, not from the scenario.
    """

    KIND: ClassVar[str] = "StepStart"
    AGENT_IDS: ClassVar[tuple[str, ...]] = ("boundary", "in_range", "live")
    TARGET_IDS: ClassVar[tuple[str, ...]] = ("targets",)
    step: int
    boundary: tuple[int, ...]
    live: tuple[int, ...]
    targets: tuple[int, ...] = ()  # live targets, whose TargetPos the agents wait for
    in_range: tuple[int, ...] = ()
    pose: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        _set(self, "step", _int(self.step, "step"))
        for name in ("boundary", "live", "targets", "in_range"):
            _set(self, name, _ids(getattr(self, name), name))
        if self.pose is not None:
            pose = _seq(self.pose, "pose", 3)
            if len(pose) != 3:
                raise ValueError(f"pose: expected (x, y, heading), got {len(pose)} values")
            _set(self, "pose", tuple(_float(v, "pose") for v in pose))
        live = set(self.live)
        for name in ("boundary", "in_range"):
            if not set(getattr(self, name)) <= live:
                raise ValueError(f"{name}: agents that are not live")


@dataclass(frozen=True, slots=True)
class Rect:
    """Supervisor -> one boundary agent: Q(k) as ``(xmin, xmax, ymin, ymax)``."""

    KIND: ClassVar[str] = "Rect"
    step: int
    rect: tuple[float, float, float, float]

    def __post_init__(self) -> None:
        _set(self, "step", _int(self.step, "step"))
        _set(self, "rect", _rect(self.rect, "rect"))


@dataclass(frozen=True, slots=True)
class AgentPos:
    """Agent -> all: beacon with p_i(k)."""

    KIND: ClassVar[str] = "AgentPos"
    AGENT_IDS: ClassVar[tuple[str, ...]] = ("agent_id",)
    step: int
    agent_id: int
    pos: Point

    def __post_init__(self) -> None:
        step, agent, pos = self.step, self.agent_id, self.pos
        if type(step) is int and type(agent) is int and 0 <= step <= INT_MAX \
                and 0 <= agent <= INT_MAX and type(pos) in (list, tuple) and len(pos) == 2:
            x, y = pos
            if type(x) is float and type(y) is float and isfinite(x) and isfinite(y):
                _set(self, "pos", (x, y))  # the fast path of a beacon from the wire
                return
        _set(self, "step", _int(step, "step"))
        _set(self, "agent_id", _int(agent, "agent_id"))
        _set(self, "pos", _point(pos, "pos"))


@dataclass(frozen=True, slots=True)
class Ghs:
    """Agent -> agent: envelope of one GHS message; ``common.protocol.ghs`` decodes ``body``."""

    KIND: ClassVar[str] = "Ghs"
    AGENT_IDS: ClassVar[tuple[str, ...]] = ("src", "dst")
    step: int
    src: int
    dst: int
    body: GhsBody

    def __post_init__(self) -> None:
        step, src, dst = self.step, self.src, self.dst
        if not (type(step) is int and type(src) is int and type(dst) is int
                and 0 <= step <= INT_MAX and 0 <= src <= INT_MAX and 0 <= dst <= INT_MAX):
            _set(self, "step", _int(step, "step"))
            _set(self, "src", _int(src, "src"))
            _set(self, "dst", _int(dst, "dst"))
        _set(self, "body", _body(self.body, "body"))


@dataclass(frozen=True, slots=True)
class Done:
    """Agent -> supervisor: end of step k for agent ``agent_id``.

    ``pos`` is p_i(k), ``goal`` p_i(k+1), ``cell`` the polygon of W_i, ``voronoi`` and ``mst``
    the Voronoi and tree neighbours. ``counters`` is a plain dict kept out of the hash: do not
    mutate it.
    """

    KIND: ClassVar[str] = "Done"
    AGENT_IDS: ClassVar[tuple[str, ...]] = ("agent_id", "voronoi", "mst")
    TARGET_IDS: ClassVar[tuple[str, ...]] = ("known_targets", "heard_targets")
    step: int
    agent_id: int
    pos: Point
    goal: Point
    centroid: Point
    cell: tuple[Point, ...]
    voronoi: tuple[int, ...]
    mst: tuple[int, ...]
    boundary: bool
    counters: dict[str, int] = field(hash=False)
    heading: float | None = None
    command: Point | None = None  # unicycle: the commanded goal (goal = position reached)
    # network information model: the Q(k) this agent knew, the targets it knew and heard itself
    rect: tuple[float, float, float, float] | None = None
    known_targets: tuple[int, ...] | None = None
    heard_targets: tuple[int, ...] | None = None
    # best-effort delivery: beacons of the radio range that did not arrive, of them reused
    beacons_missing: int | None = None
    beacons_stale: int | None = None

    def __post_init__(self) -> None:
        _set(self, "step", _int(self.step, "step"))
        _set(self, "agent_id", _int(self.agent_id, "agent_id"))
        for name in ("beacons_missing", "beacons_stale"):
            if getattr(self, name) is not None:
                _set(self, name, _int(getattr(self, name), name))
        for name in ("pos", "goal", "centroid"):
            _set(self, name, _point(getattr(self, name), name))
        _set(self, "cell", _points(self.cell, "cell"))
        _set(self, "voronoi", _ids(self.voronoi, "voronoi"))
        _set(self, "mst", _ids(self.mst, "mst"))
        _set(self, "boundary", _bool(self.boundary, "boundary"))
        _set(self, "counters", _counters(self.counters, "counters"))
        if self.heading is not None:
            _set(self, "heading", _float(self.heading, "heading"))
        if self.command is not None:
            _set(self, "command", _point(self.command, "command"))
        if self.rect is not None:
            _set(self, "rect", _rect(self.rect, "rect"))
        for name in ("known_targets", "heard_targets"):
            if getattr(self, name) is not None:
                _set(self, name, _ids(getattr(self, name), name))


@dataclass(frozen=True, slots=True)
class Stop:
    """Supervisor -> all: the run ends after step ``step``."""

    KIND: ClassVar[str] = "Stop"
    step: int
    reason: str

    def __post_init__(self) -> None:
        _set(self, "step", _int(self.step, "step"))
        _set(self, "reason", _text(self.reason, "reason", MAX_REASON_CHARS))


@dataclass(frozen=True, slots=True)
class TargetRange:
    """Supervisor -> one target (network information model): the agents its radio reaches at
    step ``step`` (the medium, ``common.protocol.medium.target_range``); it sends them its
    ``TargetPos``."""

    KIND: ClassVar[str] = "TargetRange"
    AGENT_IDS: ClassVar[tuple[str, ...]] = ("agents",)
    step: int
    agents: tuple[int, ...]

    def __post_init__(self) -> None:
        _set(self, "step", _int(self.step, "step"))
        _set(self, "agents", _ids(self.agents, "agents"))


@dataclass(frozen=True, slots=True)
class Info:
    """Agent -> tree neighbour (network information model): one part of the saturation
    (``common.protocol.convergecast``), ``final`` False going up and True coming down.

    ``rect`` is the bounding box of the beliefs and heard targets it covers; ``target_ids`` and
    ``target_pos`` the targets heard, in id order.
    """

    KIND: ClassVar[str] = "Info"
    AGENT_IDS: ClassVar[tuple[str, ...]] = ("src", "dst")
    TARGET_IDS: ClassVar[tuple[str, ...]] = ("target_ids",)
    step: int
    src: int
    dst: int
    final: bool
    rect: tuple[float, float, float, float]
    target_ids: tuple[int, ...] = ()
    target_pos: tuple[Point, ...] = ()

    def __post_init__(self) -> None:
        for name in ("step", "src", "dst"):
            _set(self, name, _int(getattr(self, name), name))
        _set(self, "final", _bool(self.final, "final"))
        _set(self, "rect", _rect(self.rect, "rect"))
        _set(self, "target_ids", _ids(self.target_ids, "target_ids"))
        _set(self, "target_pos", _points(self.target_pos, "target_pos"))
        if len(self.target_ids) != len(self.target_pos):
            raise ValueError(f"target_pos: {len(self.target_pos)} points for "
                             f"{len(self.target_ids)} target ids")
        if list(self.target_ids) != sorted(self.target_ids):
            raise ValueError("target_ids: not in increasing order")


def _rect(value: Any, name: str) -> tuple[float, float, float, float]:
    seq = _seq(value, name, 4)
    if len(seq) != 4:
        raise ValueError(f"{name}: expected 4 numbers, got {len(seq)}")
    xmin, xmax, ymin, ymax = (_float(v, name) for v in seq)
    if xmin > xmax or ymin > ymax:
        raise ValueError(f"{name}: expected xmin <= xmax and ymin <= ymax")
    return (xmin, xmax, ymin, ymax)


Message = (StepPrepare | TargetPos | StepStart | Rect | AgentPos | Ghs | Done | Stop
           | TargetRange | Info)
