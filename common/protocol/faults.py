"""The fault vocabulary of a directed link, defined once: ``FAULT_FIELDS``.

Each ``FaultField`` is one injected fault (loss, latency, jitter, duplication, reordering): its
key in the scenario's ``[faults]`` table and its ``nodes`` / ``links`` overrides, its type, unit,
allowed range and one line of help.  Everything else is derived from it: ``LinkFaults`` (the
faults of one link, used by ``common.protocol.link.Injector``), the override dataclasses of
``common.scenario.schema`` (``fault_dataclass``), the range checks of
``common.scenario.validate`` and the ``--loss`` … ``--reorder`` flags of the command line.

``FaultModel`` resolves the faults of a directed link (per link, else per process at either end,
else the default); ``model_from_spec`` builds it from a scenario's ``[faults]`` table.  The
address grammar of those tables (``kind:id``, ``kind:id@step:k``) is here too.
"""

from __future__ import annotations

from dataclasses import dataclass, field, make_dataclass

from covtrack.common.types import PROCESS_KINDS, Addr


@dataclass(frozen=True, slots=True)
class FaultField:
    """One fault of a directed link: the scenario key, the CLI flag, the range and the help."""

    name: str  # key in [faults], in its nodes/links tables, and a field of LinkFaults
    unit: str  # "" for a probability
    high: float  # allowed values: [0, high]
    help: str  # one line, without unit or range
    type: type = float

    @property
    def flag(self) -> str:
        """The command-line flag: ``latency_ms`` -> ``--latency-ms``."""
        return "--" + self.name.replace("_", "-")

    def range_text(self) -> str:
        """``[0, 0.95]`` or ``[0, 10000] ms``: the allowed values, as errors and help say them."""
        return f"[0, {self.high:g}]" + (f" {self.unit}" if self.unit else "")

    def allows(self, value: float) -> bool:
        return 0.0 <= value <= self.high


FAULT_FIELDS = (
    FaultField("loss", "", 0.95, "probability that a frame is lost"),
    FaultField("latency_ms", "ms", 10_000.0, "fixed delay of every frame"),
    FaultField("jitter_ms", "ms", 10_000.0, "extra delay drawn uniformly in [0, jitter_ms]"),
    FaultField("duplicate", "", 1.0, "probability that a frame arrives twice"),
    FaultField("reorder", "", 1.0, "probability that a frame is held back so later ones "
                                   "overtake it"),
)
FAULT_NAMES = tuple(f.name for f in FAULT_FIELDS)


def fault_dataclass(name: str, module: str, *, default: float | None = 0.0, doc: str = "",
                    kw_only: bool = False, namespace: dict | None = None) -> type:
    """A frozen dataclass ``name`` with one field per ``FAULT_FIELDS`` entry, in that order, each
    defaulting to ``default``; ``default=None`` makes every field optional (None: 'not set')."""
    fields = [(f.name, f.type if default is not None else f.type | None, field(default=default))
              for f in FAULT_FIELDS]
    ns = {"__module__": module, "__qualname__": name, "__doc__": doc, **(namespace or {})}
    return make_dataclass(name, fields, namespace=ns, frozen=True, slots=True, kw_only=kw_only)


def _no_fault(self) -> bool:
    return not any(getattr(self, f) for f in FAULT_NAMES)


LinkFaults = fault_dataclass(
    "LinkFaults", __name__, doc="The faults of one directed link (see ``FAULT_FIELDS``).",
    namespace={"none": property(_no_fault, doc="True when no fault is injected.")})


@dataclass(frozen=True, slots=True)
class FaultModel:
    """Faults of every directed link: per link, else per process (either end), else default."""

    default: LinkFaults = LinkFaults()
    per_node: dict[Addr, LinkFaults] = field(default_factory=dict)
    per_link: dict[tuple[Addr, Addr], LinkFaults] = field(default_factory=dict)
    seed: int = 0

    def for_link(self, src: Addr, dst: Addr) -> LinkFaults:
        if (src, dst) in self.per_link:
            return self.per_link[(src, dst)]
        return self.per_node.get(src) or self.per_node.get(dst) or self.default

    @property
    def none(self) -> bool:
        return (self.default.none and all(f.none for f in self.per_node.values())
                and all(f.none for f in self.per_link.values()))

    def max_delay_s(self) -> float:
        """The longest one-way delay of a frame that is not held back for reordering."""
        worst = max([self.default, *self.per_node.values(), *self.per_link.values()],
                    key=lambda f: f.latency_ms + f.jitter_ms)
        return (worst.latency_ms + worst.jitter_ms) / 1e3


def parse_addr(text: str) -> Addr:
    """``"agent:3"`` -> ("agent", 3); ValueError naming the text otherwise."""
    kind, sep, pid = text.partition(":")
    if not sep or kind not in PROCESS_KINDS or not _canonical(pid):
        raise ValueError(f"expected kind:id with kind one of {PROCESS_KINDS} and id a decimal "
                         f"number without leading zeros (agent:3), got {text!r}")
    return (kind, int(pid))


def _canonical(digits: str) -> bool:
    """An ASCII decimal as ``str(int)`` writes it: ``3``, ``10``, ``0``; not ``03`` or ``３``."""
    return digits.isascii() and digits.isdigit() and str(int(digits)) == digits


def parse_kill(text: str) -> tuple[Addr, int]:
    """``"agent:3@step:10"`` -> (("agent", 3), 10)."""
    who, sep, when = text.partition("@")
    label, sep2, step = when.partition(":")
    if not sep or label != "step" or not sep2 or not _canonical(step):
        raise ValueError(f"expected kind:id@step:k with decimal numbers without leading zeros, "
                         f"e.g. agent:3@step:10, got {text!r}")
    return parse_addr(who), int(step)


def _merged(base: LinkFaults, override) -> LinkFaults:
    values = {f: getattr(override, f) for f in FAULT_NAMES if getattr(override, f) is not None}
    return LinkFaults(**{f: getattr(base, f) for f in FAULT_NAMES} | values)


def model_from_spec(spec) -> FaultModel:
    """The FaultModel of a scenario's ``[faults]`` table (``common.scenario.schema.FaultSpec``)."""
    default = LinkFaults(*(getattr(spec, f) for f in FAULT_NAMES))
    nodes = {parse_addr(n.node): _merged(default, n) for n in spec.nodes}
    links = {(parse_addr(x.src), parse_addr(x.dst)): _merged(default, x) for x in spec.links}
    return FaultModel(default, nodes, links, spec.seed)
