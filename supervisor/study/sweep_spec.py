"""The sweep-file format of ``covtrack sweep`` (``supervisor.study.sweep``): load, check, expand.

A sweep file names a base scenario, one scenario key to vary with its values (plus keys linked to
it, e.g. ``r = 2 s``), the steps and the metric to plot; ``expand`` turns it into one ``Case``
(a scenario with ``--set``-style overrides) per value, and ``limit_cases`` into the finer grid
of the optional ``[limit]`` table.  Errors are ``ScenarioError`` lines naming file, key, value.
The format is documented in ``docs/reproduction.md``.
"""

from __future__ import annotations

import json
import math
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path

from covtrack.common.scenario.schema import Scenario, ScenarioError, apply_override, load

TABLE_KEYS = {"sweep": {"name", "base", "steps", "metric", "extra_metrics", "title", "ylabel",
                        "legend", "set"},
              "vary": {"key", "values", "linked"}, "limit": {"start", "stop", "step",
                                                               "window_steps", "name"}}
LINKED_KEYS = {"key", "scale", "offset"}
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


def _check(v, kind: str) -> bool:
    number = isinstance(v, int | float) and not isinstance(v, bool)
    return {"str": isinstance(v, str), "int": isinstance(v, int) and not isinstance(v, bool),
            "number": number and math.isfinite(v),
            "strings": isinstance(v, list) and all(isinstance(x, str) for x in v),
            "list": isinstance(v, list), "table": isinstance(v, dict)}[kind]


_KIND_NAMES = {"str": "a string", "int": "an integer", "number": "a finite number",
               "strings": "a list of strings", "list": "a list", "table": "a table"}


def _get(table: dict, key: str, kind: str, src: str, where: str, default=...):
    name = f"{where}.{key}" if where else key
    if key not in table:
        if default is ...:
            raise ScenarioError(f"{src}: {name}: required key is missing")
        return default
    if not _check(table[key], kind):
        raise ScenarioError(f"{src}: {name}: expected {_KIND_NAMES[kind]}, got {table[key]!r}")
    return table[key]


def _known(table: dict, allowed: set, src: str, where: str) -> None:
    for key in table:
        if key not in allowed:
            name = f"{where}.{key}" if where else key
            raise ScenarioError(f"{src}: {name}: unknown key (value {table[key]!r}); "
                                f"the keys are {', '.join(sorted(allowed))}")


def load_sweep(path: str | Path, steps: int | None = None, sets: tuple[str, ...] = ()) -> Sweep:
    """Read and check a sweep file; ``steps`` (``--steps``) replaces its steps and ``sets``
    (``--set``) are applied to every case after the file's ``sweep.set`` and named in the title."""
    path = Path(path)
    src = str(path)
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ScenarioError(f"{src}: cannot read the file: {exc.strerror or exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{src}: not valid TOML: {' '.join(str(exc).split())}") from None
    _known(raw, set(TABLE_KEYS), src, "")
    tables = {}
    for name in TABLE_KEYS:
        tables[name] = _get(raw, name, "table", src, "", {} if name == "limit" else ...)
        _known(tables[name], TABLE_KEYS[name], src, name)
    sw, vary = tables["sweep"], tables["vary"]
    name = _get(sw, "name", "str", src, "sweep")
    if not re.fullmatch(r"[A-Za-z0-9_-]+", name):
        raise ScenarioError(f"{src}: sweep.name: letters, digits, - and _ only, got {name!r}")
    base = (path.parent / _get(sw, "base", "str", src, "sweep")).resolve()
    if not base.is_file():
        raise ScenarioError(f"{src}: sweep.base: no such scenario file {str(base)!r}")
    n_steps = steps if steps is not None else _get(sw, "steps", "int", src, "sweep",
                                                   load(base).run.steps)
    if n_steps < 1:
        raise ScenarioError(f"{src}: sweep.steps: must be >= 1, got {n_steps}")
    metrics = [_metric(_get(sw, "metric", "str", src, "sweep"), src, "sweep.metric")]
    metrics += [_metric(m, src, "sweep.extra_metrics")
                for m in _get(sw, "extra_metrics", "strings", src, "sweep", [])]
    key, values = _vary(vary, src)
    title = _get(sw, "title", "str", src, "sweep", name)
    out = Sweep(name, base, key, values, _linked(vary, values, src),
                (*_get(sw, "set", "strings", src, "sweep", []), *sets), n_steps, metrics[0],
                tuple(metrics[1:]), title + ("\n--set " + ", ".join(sets) if sets else ""),
                _get(sw, "ylabel", "str", src, "sweep", metrics[0]),
                _get(sw, "legend", "str", src, "sweep", "{value}"),
                _limit(tables["limit"], values, n_steps, src) if tables["limit"] else None, src)
    _label(out, values[0])
    return out


def _metric(m: str, src: str, where: str) -> str:
    if m not in METRICS:
        raise ScenarioError(f"{src}: {where}: unknown metric {m!r}; one of {', '.join(METRICS)}")
    return m


def _vary(vary: dict, src: str) -> tuple[str, tuple]:
    key = _get(vary, "key", "str", src, "vary")
    if not _KEY.fullmatch(key):
        raise ScenarioError(f"{src}: vary.key: expected a key like a.b or a.b[0], got {key!r}")
    values = _get(vary, "values", "list", src, "vary")
    if not values:
        raise ScenarioError(f"{src}: vary.values: expected at least one value, got []")
    numeric = all(_check(v, "number") for v in values)
    if not numeric and not all(_check(v, "str") for v in values):
        raise ScenarioError(f"{src}: vary.values: expected all numbers or all strings, "
                            f"got {values!r}")
    if len(set(values)) != len(values):
        raise ScenarioError(f"{src}: vary.values: values repeat, got {values!r}")
    if key == "agents.count" and not all(_check(v, "int") and v >= 1 for v in values):
        raise ScenarioError(f"{src}: vary.values: agents.count needs integers >= 1, "
                            f"got {values!r}")
    return key, tuple(values)


def _linked(vary: dict, values: tuple, src: str) -> tuple[Linked, ...]:
    out = []
    for n, item in enumerate(_get(vary, "linked", "list", src, "vary", [])):
        where = f"vary.linked[{n}]"
        if not _check(item, "table"):
            raise ScenarioError(f"{src}: {where}: expected a table, got {item!r}")
        _known(item, LINKED_KEYS, src, where)
        key = _get(item, "key", "str", src, where)
        if not _KEY.fullmatch(key):
            raise ScenarioError(f"{src}: {where}.key: expected a key like a.b, got {key!r}")
        out.append(Linked(key, float(_get(item, "scale", "number", src, where, 1.0)),
                          float(_get(item, "offset", "number", src, where, 0.0))))
    if out and not all(_check(v, "number") for v in values):
        raise ScenarioError(f"{src}: vary.linked: needs numeric vary.values, got {values!r}")
    return tuple(out)


def _limit(t: dict, values: tuple, steps: int, src: str) -> Limit:
    if not all(_check(v, "number") for v in values):
        raise ScenarioError(f"{src}: limit: needs numeric vary.values, got {values!r}")
    lim = Limit(*(float(_get(t, k, "number", src, "limit")) for k in ("start", "stop", "step")),
                _get(t, "window_steps", "int", src, "limit"),
                _get(t, "name", "str", src, "limit", "max_trackable_value"))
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
    raw = tomllib.loads(sw.base.read_text(encoding="utf-8"))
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
