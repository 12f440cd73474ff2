"""Parametric studies (Tardós et al. 2018, Sec. 5, Figs. 9-17): ``covtrack sweep SWEEP.toml``.

A sweep file names a base scenario, one scenario key to vary with its values (plus keys linked to
it, ``r = 2 s``), the steps and the metric to plot.  Every value becomes one case: the base
scenario with ``--set`` overrides (``common.scenario.load``), run centralised in a pool of
``spawn``-ed worker processes, or with ``--distributed`` as real processes, one case after the
other.  ``<out>/<name>/`` gets one run directory per case, ``<name>.png`` (the metric per step,
one curve per value, as the paper's figures), ``<name>.csv`` (one row per case) and
``sweep.json``.  An optional ``[limit]`` table runs a finer grid of the varied value and reports
the largest one for which every target stays covered (``docs/reproduction.md`` defines it).
The sweep-file format is documented in ``docs/reproduction.md``.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import re
import shutil
import sys
import tomllib
from dataclasses import dataclass
from pathlib import Path

from common.scenario import Scenario, ScenarioError, apply_override, load

TABLE_KEYS = {"sweep": {"name", "base", "steps", "metric", "extra_metrics", "title", "ylabel",
                        "legend", "set"},
              "vary": {"key", "values", "linked"}, "limit": {"start", "stop", "step",
                                                               "window_steps", "name"}}
LINKED_KEYS = {"key", "scale", "offset"}
METRICS = ("cost_H", "sum_dist_to_center", "mean_dist_to_center", "targets_covered",
           "mst_length", "min_agent_spacing")
SETTLE_TOL = 0.05  # steps to settle: the metric stays within 5% of its final value
COLUMNS = ("case", "value", "final_cost_H", "final_sum_dist_to_center",
           "final_mean_dist_to_center", "final_targets_covered", "n_targets", "steps_to_settle",
           "steps_to_cover_all", "outcome", "run_dir")
LIMIT_COLUMNS = ("value", "final_targets_covered", "min_covered_in_window", "n_targets",
                 "final_sum_dist_to_center", "final_cost_H", "trackable", "run_dir")
MARKER = ".covtrack-sweep"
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


def steps_to_settle(series: list[float], tol: float = SETTLE_TOL) -> int:
    """The first step k after which the metric stays within ``tol`` x |final| of its final
    value (k = last step: it had not settled)."""
    final = series[-1]
    k = len(series) - 1
    while k > 0 and abs(series[k - 1] - final) <= tol * abs(final):
        k -= 1
    return k


def steps_to_cover_all(covered: list[float], n_targets: int) -> int | None:
    """The first step from which every target is covered up to the end (None: not at the end)."""
    if not covered or covered[-1] < n_targets:
        return None
    k = len(covered) - 1
    while k > 0 and covered[k - 1] >= n_targets:
        k -= 1
    return k


def run_case(sc: Scenario, out: Path, distributed: bool, run_id: str) -> dict:
    """One case, centralised or as real processes (a top-level function: workers pickle it)."""
    if distributed:
        from supervisor.launch import run_distributed

        summary = run_distributed(sc, out, run_id, rerun="off", progress=False)
    else:
        from supervisor.central import run_centralized

        summary = run_centralized(sc, out, rerun="off", progress=False)
    return {"outcome": summary["outcome"], "wall_time_s": summary["wall_time_s"],
            "error": summary.get("error")}


def _execute(jobs: list[tuple], workers: int, progress: bool) -> list[dict]:
    """Run the jobs: in ``workers`` spawned processes, or here one after the other."""
    from supervisor.progress import Progress

    bar = Progress(len(jobs), "cases", enabled=progress)
    results: list = [None] * len(jobs)
    if workers <= 1:
        for n, job in enumerate(jobs):
            results[n] = run_case(*job)
            bar.update()
        return results
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
        futures = {pool.submit(run_case, *job): n for n, job in enumerate(jobs)}
        for fut in as_completed(futures):
            results[futures[fut]] = fut.result()
            bar.update()
    return results


def case_row(case: Case, run_dir: Path, metric: str, outcome: str) -> dict:
    """The CSV row of one case, from its run directory's metrics.csv."""
    from supervisor.rundir import read_metrics

    rows = read_metrics(run_dir)
    if not rows:  # a failed distributed case
        return {**dict.fromkeys(COLUMNS), "case": case.slug, "value": case.value,
                "outcome": outcome, "run_dir": str(run_dir)}
    last, n = rows[-1], case.scenario.n_targets
    return {"case": case.slug, "value": case.value, "final_cost_H": last["cost_H"],
            "final_sum_dist_to_center": last["sum_dist_to_center"],
            "final_mean_dist_to_center": last["mean_dist_to_center"],
            "final_targets_covered": int(last["targets_covered"]), "n_targets": n,
            "steps_to_settle": steps_to_settle([r[metric] for r in rows]),
            "steps_to_cover_all": steps_to_cover_all([r["targets_covered"] for r in rows], n),
            "outcome": outcome, "run_dir": str(run_dir)}


def limit_row(case: Case, run_dir: Path, window: int, outcome: str) -> dict:
    from supervisor.rundir import read_metrics

    rows = read_metrics(run_dir)
    if outcome != "completed" or len(rows) < window:  # a failed case is not a tracked one
        return {**dict.fromkeys(LIMIT_COLUMNS), "value": case.value, "trackable": 0,
                "run_dir": str(run_dir)}
    n, low = case.scenario.n_targets, int(min(r["targets_covered"] for r in rows[-window:]))
    return {"value": case.value, "final_targets_covered": int(rows[-1]["targets_covered"]),
            "min_covered_in_window": low, "n_targets": n,
            "final_sum_dist_to_center": rows[-1]["sum_dist_to_center"],
            "final_cost_H": rows[-1]["cost_H"], "trackable": int(low >= n),
            "run_dir": str(run_dir)}


def max_trackable(rows: list[dict]) -> tuple[float | None, float | None]:
    """(the largest grid value below the first untrackable one, that first untrackable one)."""
    best = None
    for row in sorted(rows, key=lambda r: r["value"]):
        if not row["trackable"]:
            return best, row["value"]
        best = row["value"]
    return best, None


def _write_csv(path: Path, columns: tuple, rows: list[dict]) -> None:
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=columns)
        w.writeheader()
        w.writerows({k: ("" if r[k] is None else r[k]) for k in columns} for r in rows)


def _prepare(out: Path) -> None:
    """An empty output directory; a previous sweep's output (it has the marker) is replaced."""
    if out.exists():
        if not (out / MARKER).exists():
            if any(out.iterdir()):
                raise ScenarioError(f"{out}: exists and is not a sweep's output; not replacing it")
        else:
            shutil.rmtree(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / MARKER).write_text("written by covtrack sweep; replaced by the next run\n")


def _figures(sw: Sweep, out: Path, cases: list[Case]) -> list[str]:
    from supervisor.plots import PLOT_METRICS, plot_sweep
    from supervisor.rundir import read_metrics

    rows = {c.slug: read_metrics(out / c.slug) for c in cases}
    written = []
    for n, metric in enumerate((sw.metric, *sw.extra_metrics)):
        series = {c.label: [r[metric] for r in rows[c.slug]] for c in cases}
        png = out / (f"{sw.name}.png" if n == 0 else f"{sw.name}_{metric}.png")
        ylabel = sw.ylabel if n == 0 else PLOT_METRICS.get(metric, metric)
        plot_sweep(png, series, ylabel, sw.title)
        written.append(png.name)
    return written


def run_sweep(sw: Sweep, out_root: Path, *, workers: int | None = None,
              distributed: bool = False, progress: bool = True, limit: bool = True) -> dict:
    """Run every case (and the ``[limit]`` grid); write the figures, CSVs and sweep.json."""
    import time

    t0 = time.perf_counter()
    cases, extra = expand(sw), (limit_cases(sw) if limit else [])
    out = Path(out_root) / sw.name
    _prepare(out)
    workers = 1 if distributed else max(1, workers or os.cpu_count() or 1)
    jobs = [(c.scenario, out / c.slug, distributed, c.scenario.run.name)
            for c in (*cases, *extra)]
    results = _execute(jobs, workers, progress)
    results, lresults = results[:len(cases)], results[len(cases):]
    pairs = list(zip(cases, results, strict=True))
    rows = [case_row(c, out / c.slug, sw.metric, r["outcome"]) for c, r in pairs]
    _write_csv(out / f"{sw.name}.csv", COLUMNS, rows)
    summary = {"sweep": sw.name, "source": sw.source, "base": str(sw.base), "key": sw.key,
               "mode": "distributed" if distributed else "centralized", "workers": workers,
               "steps": sw.steps, "metric": sw.metric, "settle_tolerance": SETTLE_TOL,
               "cases": [{"value": c.value, "run_dir": c.slug, "overrides": list(c.overrides),
                          "outcome": r["outcome"], "error": r["error"]}
                         for c, r in pairs],
               "figures": _figures(sw, out, cases), "table": f"{sw.name}.csv"}
    if extra:
        lrows = [limit_row(c, out / c.slug, sw.limit.window_steps, r["outcome"])
                 for c, r in zip(extra, lresults, strict=True)]
        _write_csv(out / "limit.csv", LIMIT_COLUMNS, lrows)
        best, first_bad = max_trackable(lrows)
        summary.update({sw.limit.name: best, "first_untrackable_value": first_bad,
                        "limit_grid": limit_values(sw.limit), "limit_table": "limit.csv",
                        "limit_definition": "all targets covered at every one of the last "
                        f"{sw.limit.window_steps} of {sw.steps} steps"})
    summary["wall_time_s"] = time.perf_counter() - t0
    (out / "sweep.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary


def _add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("sweep_file", help="a sweep TOML file (scenarios/sweeps/*.toml)")
    p.add_argument("--out", default="runs/sweeps", help="output root (default runs/sweeps)")
    p.add_argument("--workers", type=int, default=None,
                   help="parallel worker processes for centralised cases (default: CPU count)")
    p.add_argument("--distributed", action="store_true",
                   help="run each case as real processes over Zenoh, one case at a time")
    p.add_argument("--steps", type=int, default=None, help="replace the sweep file's steps")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario key in every case (repeatable), after sweep.set")
    p.add_argument("--no-limit", action="store_true", help="skip the [limit] grid")
    p.add_argument("--no-progress", action="store_true")


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Add ``covtrack sweep`` to the CLI's subparsers."""
    p = subparsers.add_parser("sweep", help="run a parametric study (scenarios/sweeps/*.toml)")
    _add_arguments(p)
    return p


def cmd_sweep(args) -> int:
    sw = load_sweep(args.sweep_file, args.steps, tuple(args.overrides))
    s = run_sweep(sw, Path(args.out), workers=args.workers, distributed=args.distributed,
                  progress=not args.no_progress, limit=not args.no_limit)
    out = Path(args.out) / sw.name
    with open(out / s["table"], newline="") as f:
        for row in csv.DictReader(f):
            print(_describe(row))
    if sw.limit is not None and sw.limit.name in s:
        print(f"{sw.limit.name} = {s[sw.limit.name]} ({s['limit_definition']})")
    failed = [c for c in s["cases"] if c["outcome"] != "completed"]
    print(f"{len(s['cases']) - len(failed)}/{len(s['cases'])} cases completed in "
          f"{s['wall_time_s']:.1f} s -> {out}")
    return 0 if not failed else 1


def _describe(row: dict) -> str:
    return (f"{row['value']:>10}: H = {float(row['final_cost_H']):8.3f}  "
            f"sum d = {float(row['final_sum_dist_to_center']):7.3f}  "
            f"mean d = {float(row['final_mean_dist_to_center']):6.3f}  "
            f"covered {row['final_targets_covered']}/{row['n_targets']}  "
            f"settle {row['steps_to_settle']}  {row['outcome']}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m supervisor.sweep", description=__doc__)
    _add_arguments(parser)
    args = parser.parse_args(argv)
    try:
        return cmd_sweep(args)
    except ScenarioError as exc:
        print(f"covtrack: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
