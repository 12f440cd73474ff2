"""The sweep-file format of ``covtrack sweep`` (``supervisor.study.sweep``): load and check.

A sweep file names a base scenario, the scenario keys to vary with their values (one ``[vary]``
table, or several ``[[vary]]`` tables whose values form a product grid; each with keys linked to
it, e.g. ``r = 2 s``), optionally ``[replicates]`` (a list of seeds: every grid point runs once
per seed, written to ``run.seed`` and / or ``faults.seed``), the steps and the metric to plot.
``sweep_cases.expand`` turns it into cases.  The file's tables are dataclasses (``SweepFile``)
checked and converted by the scenario files' validator, ``common.scenario.tables.Reader``; the
checks across keys follow here.  Errors are ``ScenarioError`` lines naming file, key, value.
The format is documented in ``docs/reproduction.md``.
"""

from __future__ import annotations

import difflib
import re
from dataclasses import dataclass
from pathlib import Path

from covtrack.common.scenario.schema import ScenarioError, load
from covtrack.common.scenario.tables import Reader, read_toml
from covtrack.supervisor.output.rundir import COLUMNS

METRICS = tuple(c for c in COLUMNS if c != "step")  # any metrics.csv column (message counts too)
SEED_KEYS = ("run.seed", "faults.seed")
KEY = re.compile(r"([A-Za-z0-9_]+(?:\.[A-Za-z0-9_]+)*)(?:\[(\d+)\])?")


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
    legend: str | None = None  # in a grid: this key's part of a label; None: "<key> = {value}"


@dataclass(frozen=True, slots=True)
class ReplicatesTable:
    seeds: tuple[int, ...]
    keys: tuple[str, ...] = ("run.seed",)


@dataclass(frozen=True, slots=True)
class SweepFile:
    """A sweep file's tables, checked and converted by ``common.scenario.tables.Reader``."""

    sweep: SweepTable
    vary: VaryTable | tuple[VaryTable, ...]
    limit: Limit | None = None
    replicates: ReplicatesTable | None = None


@dataclass(frozen=True, slots=True)
class Axis:
    """One varied key of the grid: its values, linked keys and label format."""

    key: str
    values: tuple
    linked: tuple[Linked, ...]
    legend: str


@dataclass(frozen=True, slots=True)
class Sweep:
    name: str
    base: Path
    axes: tuple[Axis, ...]  # one for a [vary] table; the grid is their product
    seeds: tuple[int, ...]  # replicates: one run per seed and grid point; () for none
    seed_keys: tuple[str, ...]  # the scenario keys each replicate's seed is written to
    sets: tuple[str, ...]
    steps: int
    metric: str
    extra_metrics: tuple[str, ...]
    title: str
    ylabel: str
    legend: str
    limit: Limit | None
    source: str
    cli_sets: tuple[str, ...] = ()  # the --set part of ``sets`` (sweep.json, to re-plot)

    @property
    def key(self) -> str:
        """The first varied key (the only one with ``[limit]``)."""
        return self.axes[0].key

    @property
    def values(self) -> tuple:
        return self.axes[0].values

    @property
    def keys(self) -> tuple[str, ...]:
        return tuple(a.key for a in self.axes)


def numbers(values: tuple) -> bool:
    return all(isinstance(v, int | float) and not isinstance(v, bool) for v in values)


def load_sweep(path: str | Path, steps: int | None = None, sets: tuple[str, ...] = (),
               seeds: tuple[int, ...] | None = None) -> Sweep:
    """Read and check a sweep file; ``steps`` (``--steps``) replaces its steps, ``sets``
    (``--set``) are applied to every case after the file's ``sweep.set`` and named in the title,
    ``seeds`` (``--seeds``) replaces ``replicates.seeds``."""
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
    axes = _axes(f.vary, src)
    seeds_, seed_keys = _replicates(f.replicates, seeds, axes, src)
    limit = None if f.limit is None else _check_limit(f.limit, axes, n_steps, src)
    title = (sw.title or sw.name) + ("\n--set " + ", ".join(sets) if sets else "")
    out = Sweep(sw.name, base, axes, seeds_, seed_keys, (*sw.set, *sets), n_steps, metric,
                extra, title, sw.ylabel or metric, sw.legend, limit, src, tuple(sets))
    if len(axes) == 1:  # one key: sweep.legend labels the curves; a grid: each key's legend
        label(out.legend, out.values[0], src, "sweep.legend")
    else:
        for n, a in enumerate(axes):
            label(a.legend, a.values[0], src, f"vary[{n}].legend")
    return out


def _metric(m: str, src: str, where: str) -> str:
    if m not in METRICS:
        close = difflib.get_close_matches(m, METRICS, n=1)
        hint = f"did you mean {close[0]}? " if close else ""
        raise ScenarioError(f"{src}: {where}: unknown metric {m!r}; {hint}a metrics.csv column: "
                            f"{', '.join(METRICS)}")
    return m


def _axes(vary, src: str) -> tuple[Axis, ...]:
    """The checked axes of ``[vary]`` (one table) or ``[[vary]]`` (a list of tables)."""
    tables = (vary,) if isinstance(vary, VaryTable) else vary
    if not tables:
        raise ScenarioError(f"{src}: vary: expected a table or at least one [[vary]], got []")
    axes = []
    for n, t in enumerate(tables):
        where = "vary" if isinstance(vary, VaryTable) else f"vary[{n}]"
        _check_vary(t, src, where)
        if t.key in (a.key for a in axes):
            raise ScenarioError(f"{src}: {where}.key: {t.key!r} is varied twice")
        tail = t.key.rsplit(".", 1)[-1]
        axes.append(Axis(t.key, t.values, t.linked, t.legend or f"{tail} = {{value}}"))
    return tuple(axes)


def _check_vary(vary: VaryTable, src: str, where: str) -> None:
    key, values = vary.key, vary.values
    if not KEY.fullmatch(key):
        raise ScenarioError(f"{src}: {where}.key: expected a key like a.b or a.b[0], got {key!r}")
    if not values:
        raise ScenarioError(f"{src}: {where}.values: expected at least one value, got []")
    if not numbers(values) and not all(isinstance(v, str) for v in values):
        raise ScenarioError(f"{src}: {where}.values: expected all numbers or all strings, "
                            f"got {list(values)!r}")
    if len(set(values)) != len(values):
        raise ScenarioError(f"{src}: {where}.values: values repeat, got {list(values)!r}")
    if key == "agents.count" and not all(isinstance(v, int) and v >= 1 for v in values):
        raise ScenarioError(f"{src}: {where}.values: agents.count needs integers >= 1, "
                            f"got {list(values)!r}")
    for n, ln in enumerate(vary.linked):
        if not KEY.fullmatch(ln.key):
            raise ScenarioError(f"{src}: {where}.linked[{n}].key: expected a key like a.b, "
                                f"got {ln.key!r}")
    if vary.linked and not numbers(values):
        raise ScenarioError(f"{src}: {where}.linked: needs numeric {where}.values, "
                            f"got {list(values)!r}")


def _replicates(table: ReplicatesTable | None, seeds: tuple[int, ...] | None,
                axes: tuple[Axis, ...], src: str) -> tuple[tuple[int, ...], tuple[str, ...]]:
    """(seeds, seed keys): ``[replicates]`` checked, its seeds replaced by ``--seeds``."""
    keys = table.keys if table is not None else SEED_KEYS[:1]
    chosen = seeds if seeds is not None else (table.seeds if table is not None else ())
    where = "--seeds" if seeds is not None else "replicates.seeds"
    if (table is not None or seeds is not None) and not chosen:
        raise ScenarioError(f"{src}: {where}: expected at least one seed, got []")
    if len(set(chosen)) != len(chosen):
        raise ScenarioError(f"{src}: {where}: seeds repeat, got {list(chosen)!r}")
    bad = [k for k in keys if k not in SEED_KEYS]
    if bad or not keys or len(set(keys)) != len(keys):
        raise ScenarioError(f"{src}: replicates.keys: expected some of "
                            f"{', '.join(SEED_KEYS)} (each once), got {list(keys)!r}")
    varied = [k for k in keys if chosen and k in (a.key for a in axes)]
    if varied:
        raise ScenarioError(f"{src}: replicates.keys: {varied[0]} is also a varied key")
    return tuple(chosen), tuple(keys)


def _check_limit(lim: Limit, axes: tuple[Axis, ...], steps: int, src: str) -> Limit:
    if len(axes) != 1:
        raise ScenarioError(f"{src}: limit: needs a single [vary] table, got {len(axes)}")
    if not numbers(axes[0].values):
        raise ScenarioError(f"{src}: limit: needs numeric vary.values, "
                            f"got {list(axes[0].values)!r}")
    if not lim.start < lim.stop:
        raise ScenarioError(f"{src}: limit.stop: must be > limit.start = {lim.start}, "
                            f"got {lim.stop}")
    if not lim.step > 0:
        raise ScenarioError(f"{src}: limit.step: must be > 0, got {lim.step}")
    if not 1 <= lim.window_steps <= steps:
        raise ScenarioError(f"{src}: limit.window_steps: must be in [1, steps = {steps}], "
                            f"got {lim.window_steps}")
    return lim


def label(fmt: str, value, src: str, where: str) -> str:
    """``fmt.format(value=value)``; a format that fails is a ``ScenarioError`` naming ``where``."""
    try:
        return fmt.format(value=value)
    except (KeyError, IndexError, ValueError) as exc:
        raise ScenarioError(f"{src}: {where}: cannot format {fmt!r} with "
                            f"value={value!r}: {exc}") from None
