"""A sweep's cases (``supervisor.study.sweep``): the grid of varied values times the replicates.

``expand`` turns a checked ``Sweep`` (``sweep_spec``) into one ``Case`` per grid point and seed:
the grid is the product of the axes' values (the first axis varies slowest), each point runs
once per seed of ``[replicates]`` (or once, with the scenario's own seeds, without).  A case is
the base scenario loaded with ``--set``-style overrides, in this order: ``sweep.set`` and the
command line's ``--set``, ``run.steps``, ``run.name`` (``<name>-<case>``, also the distributed
run's id), each varied key with its linked keys, then the seed keys.  ``limit_cases`` gives the
finer grid of the optional ``[limit]`` table (one key, no replicates).
"""

from __future__ import annotations

import itertools
import json
import math
import re
from dataclasses import dataclass

from covtrack.common.scenario.schema import Scenario, ScenarioError, apply_override, load
from covtrack.common.scenario.tables import read_toml
from covtrack.supervisor.study.sweep_spec import KEY, Limit, Sweep, label


@dataclass(frozen=True, slots=True)
class Case:
    index: int
    value: float | int | str | tuple  # the varied value; a tuple (one per key) in a grid
    label: str  # the legend entry of its grid point
    slug: str  # the run directory's name
    overrides: tuple[str, ...]
    scenario: Scenario
    values: tuple = ()  # one value per varied key
    point: int = 0  # the grid point's index (cases of one point differ only in the seed)
    replicate: int | None = None  # the index of its seed in replicates.seeds; None: none
    seed: int | None = None  # that seed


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


def near_base(base: Scenario, n: int) -> list[list[float]]:
    """The block layout centred on the base's agents, with their nearest-neighbour spacing."""
    pos = base.agents.positions
    center = (sum(p[0] for p in pos) / len(pos), sum(p[1] for p in pos) / len(pos))
    gaps = [math.dist(p, q) for i, p in enumerate(pos) for q in pos[i + 1:]]
    return block_layout(n, center, min(gaps) if gaps else base.agents.layout_spacing_m)


def _set_key(raw: dict, key: str, value, src: str, where: str) -> str:
    """The ``--set`` override writing ``value`` at ``key`` (``a.b[i]`` replaces one element of
    the list the base holds there)."""
    path, index = KEY.fullmatch(key).groups()
    if index is not None:
        node = raw
        for part in path.split("."):
            node = node.get(part) if isinstance(node, dict) else None
        if not isinstance(node, list) or int(index) >= len(node):
            raise ScenarioError(f"{src}: {where}: {key!r}: the base scenario holds no list with "
                                f"element {index} there (it holds {node!r})")
        value = [value if n == int(index) else v for n, v in enumerate(node)]
    return f"{path}={json.dumps(value)}"


def slug(value) -> str:
    text = f"{value:g}" if isinstance(value, float) else str(value)
    return re.sub(r"[^A-Za-z0-9_-]", "-", text.replace(".", "p"))


def _axis_overrides(sw: Sweep, raw: dict, base: Scenario, values: tuple) -> list[str]:
    out = []
    grid = len(sw.axes) > 1
    for n, (axis, value) in enumerate(zip(sw.axes, values, strict=True)):
        where = f"vary[{n}]" if grid else "vary"
        if axis.key == "agents.count":
            out.append(f"agents.positions={json.dumps(near_base(base, value))}")
        out.append(_set_key(raw, axis.key, value, sw.source, f"{where}.key"))
        for m, ln in enumerate(axis.linked):
            lv = round(ln.scale * value + ln.offset, 12)
            out.append(_set_key(raw, ln.key, lv, sw.source, f"{where}.linked[{m}].key"))
    return out


def point_label(sw: Sweep, values: tuple) -> str:
    """The legend entry of a grid point: ``sweep.legend`` for one key, else each key's legend
    joined by ", "."""
    if len(sw.axes) == 1:
        return label(sw.legend, values[0], sw.source, "sweep.legend")
    return ", ".join(label(a.legend, v, sw.source, f"vary[{n}].legend")
                     for n, (a, v) in enumerate(zip(sw.axes, values, strict=True)))


def _case(sw: Sweep, raw: dict, base: Scenario, index: int, point: int, values: tuple, *,
          replicate: int | None = None, prefix: str = "") -> Case:
    seed = None if replicate is None else sw.seeds[replicate]
    name = f"{prefix}{point:02d}_" + "_".join(slug(v) for v in values)
    name += "" if seed is None else f"_seed{seed}"
    run_name = f"{sw.name}-{name.replace('/', '-')}"  # also the distributed run's id
    overrides = [*sw.sets, f"run.steps={sw.steps}", f'run.name="{run_name}"',
                 *_axis_overrides(sw, raw, base, values),
                 *([] if seed is None else [f"{k}={seed}" for k in sw.seed_keys])]
    value = values[0] if len(values) == 1 else values
    try:
        sc = load(sw.base, overrides)
    except ScenarioError as exc:
        what = ", ".join(f"{a.key} = {v!r}" for a, v in zip(sw.axes, values, strict=True))
        raise ScenarioError(f"{sw.source}: case {what}: {exc}") from None
    return Case(index, value, point_label(sw, values), name, tuple(overrides), sc,
                tuple(values), point, replicate, seed if seed is not None else sc.run.seed)


def _base(sw: Sweep) -> tuple[dict, Scenario]:
    raw = read_toml(sw.base)
    for item in sw.sets:
        apply_override(raw, item, sw.source)
    try:
        return raw, load(sw.base, list(sw.sets))
    except ScenarioError as exc:
        raise ScenarioError(f"{sw.source}: sweep.set: {exc}") from None


def grid(sw: Sweep) -> list[tuple]:
    """The grid points: the product of the axes' values, the first axis slowest."""
    return list(itertools.product(*(a.values for a in sw.axes)))


def expand(sw: Sweep) -> list[Case]:
    """One checked case per grid point and replicate (point by point, seeds in order)."""
    raw, base = _base(sw)
    reps = range(len(sw.seeds)) if sw.seeds else [None]
    pairs = [(p, values, r) for p, values in enumerate(grid(sw)) for r in reps]
    return [_case(sw, raw, base, n, p, values, replicate=r)
            for n, (p, values, r) in enumerate(pairs)]


def limit_values(lim: Limit) -> list[float]:
    n = math.floor((lim.stop - lim.start) / lim.step + 1e-9)
    return [round(lim.start + k * lim.step, 10) for k in range(n + 1)]


def limit_cases(sw: Sweep) -> list[Case]:
    """The ``[limit]`` grid's cases (none without a ``[limit]`` table; never replicated)."""
    if sw.limit is None:
        return []
    raw, base = _base(sw)
    return [_case(sw, raw, base, n, n, (v,), prefix="limit/")
            for n, v in enumerate(limit_values(sw.limit))]
