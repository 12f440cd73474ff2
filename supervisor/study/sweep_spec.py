"""The sweep-file format of ``covtrack sweep`` (``supervisor.study.sweep``): load, check, expand.

A sweep file names a base scenario, one scenario key to vary with its values (plus keys linked to
it, e.g. ``r = 2 s``), the steps and the metric to plot; ``expand`` turns it into one ``Case``
(a scenario with ``--set``-style overrides) per value, and ``limit_cases`` into the finer grid
of the optional ``[limit]`` table.  The file's tables are dataclasses (``SweepFile``) checked and
converted by the scenario files' validator, ``common.scenario.tables.Reader``; the checks across
keys follow here.  Errors are ``ScenarioError`` lines naming file, key, value.
The format is documented in ``docs/reproduction.md``.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass
from pathlib import Path

from covtrack.common.scenario.schema import Scenario, ScenarioError, apply_override, load
from covtrack.common.scenario.tables import Reader, read_toml

METRICS = ("cost_H", "sum_dist_to_center", "mean_dist_to_center", "targets_covered",
           "mst_length", "min_agent_spacing")
_KEY = re.compile(r"([A-Za-z0-9_]+(?:\.[A-Za-z0-9_]+)*)(?:\[(\d+)\])?")


@dataclass(frozen=True, slots=True)
class Linked:
    key: str
    scale: float = 1.0  # linked value = scale * value + offset
    offset: float = 0.0


@dataclass(frozen=True, slots=True)
class Limit:
    start: float
    stop: float
    step: float
    window_steps: int  # all targets covered at every one of the run's last window_steps steps
    name: str = "max_trackable_value"


@dataclass(frozen=True, slots=True)
class SweepTable:
    """The ``[sweep]`` table as written (``Sweep`` is the checked, resolved result)."""

    name: str
    base: str  # the base scenario, relative to the sweep file
    metric: str
    steps: int | None = None  # None: the base scenario's run.steps
    extra_metrics: tuple[str, ...] = ()
    title: str | None = None  # None: the name
    ylabel: str | None = None  # None: the metric
    legend: str = "{value}"
    set: tuple[str, ...] = ()


@dataclass(frozen=True, slots=True)
class VaryTable:
    key: str
    values: tuple[int | float | str, ...]
    linked: tuple[Linked, ...] = ()


@dataclass(frozen=True, slots=True)
class SweepFile:
    """A sweep file's tables, checked and converted by ``common.scenario.tables.Reader``."""

    sweep: SweepTable
    vary: VaryTable
    limit: Limit | None = None


@dataclass(frozen=True, slots=True)
class Sweep:
    name: str
    base: Path
    key: str
    values: tuple
    linked: tuple[Linked, ...]
    sets: tuple[str, ...]
    steps: int
    metric: str
    extra_metrics: tuple[str, ...]
    title: str
    ylabel: str
    legend: str
    limit: Limit | None
    source: str


@dataclass(frozen=True, slots=True)
class Case:
    index: int
    value: float | int | str
    label: str  # the legend entry
    slug: str  # the run directory's name
    overrides: tuple[str, ...]
    scenario: Scenario


def _numbers(values: tuple) -> bool:
    return all(isinstance(v, int | float) and not isinstance(v, bool) for v in values)


def load_sweep(path: str | Path, steps: int | None = None, sets: tuple[str, ...] = ()) -> Sweep:
    """Read and check a sweep file; ``steps`` (``--steps``) replaces its steps and ``sets``
    (``--set``) are applied to every case after the file's ``sweep.set`` and named in the title."""
    path = Path(path)
    src = str(path)
    f = Reader(src).build(SweepFile, read_toml(path))
    sw = f.sweep
    if not re.fullmatch(r"[A-Za-z0-9_-]+", sw.name):
        raise ScenarioError(f"{src}: sweep.name: letters, digits, - and _ only, got {sw.name!r}")
    base = (path.parent / sw.base).resolve()
    if not base.is_file():
        raise ScenarioError(f"{src}: sweep.base: no such scenario file {str(base)!r}")
    n_steps = steps if steps is not None else sw.steps
    if n_steps is None:
        n_steps = load(base).run.steps
    if n_steps < 1:
        raise ScenarioError(f"{src}: sweep.steps: must be >= 1, got {n_steps}")
    metric = _metric(sw.metric, src, "sweep.metric")
    extra = tuple(_metric(m, src, "sweep.extra_metrics") for m in sw.extra_metrics)
    _check_vary(f.vary, src)
    limit = None if f.limit is None else _check_limit(f.limit, f.vary.values, n_steps, src)
    title = (sw.title or sw.name) + ("\n--set " + ", ".join(sets) if sets else "")
    out = Sweep(sw.name, base, f.vary.key, f.vary.values, f.vary.linked, (*sw.set, *sets),
                n_steps, metric, extra, title, sw.ylabel or metric, sw.legend, limit, src)
    _label(out, out.values[0])
    return out


def _metric(m: str, src: str, where: str) -> str:
    if m not in METRICS:
        raise ScenarioError(f"{src}: {where}: unknown metric {m!r}; one of {', '.join(METRICS)}")
    return m


def _check_vary(vary: VaryTable, src: str) -> None:
    key, values = vary.key, vary.values
    if not _KEY.fullmatch(key):
        raise ScenarioError(f"{src}: vary.key: expected a key like a.b or a.b[0], got {key!r}")
    if not values:
        raise ScenarioError(f"{src}: vary.values: expected at least one value, got []")
    if not _numbers(values) and not all(isinstance(v, str) for v in values):
        raise ScenarioError(f"{src}: vary.values: expected all numbers or all strings, "
                            f"got {list(values)!r}")
    if len(set(values)) != len(values):
        raise ScenarioError(f"{src}: vary.values: values repeat, got {list(values)!r}")
    if key == "agents.count" and not all(isinstance(v, int) and v >= 1 for v in values):
        raise ScenarioError(f"{src}: vary.values: agents.count needs integers >= 1, "
                            f"got {list(values)!r}")
    for n, ln in enumerate(vary.linked):
        if not _KEY.fullmatch(ln.key):
            raise ScenarioError(f"{src}: vary.linked[{n}].key: expected a key like a.b, "
                                f"got {ln.key!r}")
    if vary.linked and not _numbers(values):
        raise ScenarioError(f"{src}: vary.linked: needs numeric vary.values, got {list(values)!r}")


def _check_limit(lim: Limit, values: tuple, steps: int, src: str) -> Limit:
    if not _numbers(values):
        raise ScenarioError(f"{src}: limit: needs numeric vary.values, got {list(values)!r}")
    if not lim.start < lim.stop:
        raise ScenarioError(f"{src}: limit.stop: must be > limit.start = {lim.start}, "
                            f"got {lim.stop}")
    if not lim.step > 0:
        raise ScenarioError(f"{src}: limit.step: must be > 0, got {lim.step}")
    if not 1 <= lim.window_steps <= steps:
        raise ScenarioError(f"{src}: limit.window_steps: must be in [1, steps = {steps}], "
                            f"got {lim.window_steps}")
    return lim


def _label(sw: Sweep, value) -> str:
    try:
        return sw.legend.format(value=value)
    except (KeyError, IndexError, ValueError) as exc:
        raise ScenarioError(f"{sw.source}: sweep.legend: cannot format {sw.legend!r} with "
                            f"value={value!r}: {exc}") from None


def block_layout(n: int, center: tuple[float, float], spacing: float) -> list[list[float]]:
    """``n`` agents in columns of ceil(sqrt n), ``spacing`` apart, centred on ``center``; a short
    last column is centred in y.  With the base's 6 agents this gives the base's positions."""
    rows = math.ceil(math.sqrt(n))
    cols = math.ceil(n / rows)
    pts = []
    for c in range(cols):
        k = min(rows, n - c * rows)
        x = center[0] + (c - (cols - 1) / 2) * spacing
        pts += [[round(x, 9), round(center[1] + (r - (k - 1) / 2) * spacing, 9)]
                for r in range(k)]
    return pts


def _near_base(base: Scenario, n: int) -> list[list[float]]:
    """The block layout centred on the base's agents, with their nearest-neighbour spacing."""
    pos = base.agents.positions
    center = (sum(p[0] for p in pos) / len(pos), sum(p[1] for p in pos) / len(pos))
    gaps = [math.dist(p, q) for i, p in enumerate(pos) for q in pos[i + 1:]]
    return block_layout(n, center, min(gaps) if gaps else base.agents.layout_spacing_m)


def _set_key(raw: dict, key: str, value, src: str, where: str) -> str:
    """The ``--set`` override writing ``value`` at ``key`` (``a.b[i]`` replaces one element of
    the list the base holds there)."""
    path, index = _KEY.fullmatch(key).groups()
    if index is not None:
        node = raw
        for part in path.split("."):
            node = node.get(part) if isinstance(node, dict) else None
        if not isinstance(node, list) or int(index) >= len(node):
            raise ScenarioError(f"{src}: {where}: {key!r}: the base scenario holds no list with "
                                f"element {index} there (it holds {node!r})")
        value = [value if n == int(index) else v for n, v in enumerate(node)]
    return f"{path}={json.dumps(value)}"


def _slug(value) -> str:
    text = f"{value:g}" if isinstance(value, float) else str(value)
    return re.sub(r"[^A-Za-z0-9_-]", "-", text.replace(".", "p"))


def _case(sw: Sweep, raw: dict, base: Scenario, index: int, value, prefix: str = "") -> Case:
    slug = f"{prefix}{index:02d}_{_slug(value)}"
    run_name = f"{sw.name}-{slug.replace('/', '-')}"  # also the distributed run's id
    overrides = [*sw.sets, f"run.steps={sw.steps}", f'run.name="{run_name}"']
    if sw.key == "agents.count":
        overrides.append(f"agents.positions={json.dumps(_near_base(base, value))}")
    overrides.append(_set_key(raw, sw.key, value, sw.source, "vary.key"))
    for n, ln in enumerate(sw.linked):
        lv = round(ln.scale * value + ln.offset, 12)
        overrides.append(_set_key(raw, ln.key, lv, sw.source, f"vary.linked[{n}].key"))
    try:
        sc = load(sw.base, overrides)
    except ScenarioError as exc:
        raise ScenarioError(f"{sw.source}: case {sw.key} = {value!r}: {exc}") from None
    return Case(index, value, _label(sw, value), slug, tuple(overrides), sc)


def _base(sw: Sweep) -> tuple[dict, Scenario]:
    raw = read_toml(sw.base)
    for item in sw.sets:
        apply_override(raw, item, sw.source)
    try:
        return raw, load(sw.base, list(sw.sets))
    except ScenarioError as exc:
        raise ScenarioError(f"{sw.source}: sweep.set: {exc}") from None


def expand(sw: Sweep) -> list[Case]:
    """One checked case per value of ``vary.values``."""
    raw, base = _base(sw)
    return [_case(sw, raw, base, n, v) for n, v in enumerate(sw.values)]


def limit_values(lim: Limit) -> list[float]:
    n = math.floor((lim.stop - lim.start) / lim.step + 1e-9)
    return [round(lim.start + k * lim.step, 10) for k in range(n + 1)]


def limit_cases(sw: Sweep) -> list[Case]:
    """The ``[limit]`` grid's cases (none without a ``[limit]`` table)."""
    if sw.limit is None:
        return []
    raw, base = _base(sw)
    return [_case(sw, raw, base, n, v, "limit/") for n, v in enumerate(limit_values(sw.limit))]
