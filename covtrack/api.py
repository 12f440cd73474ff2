"""The Python API: the ``covtrack`` verbs as functions, for a script or a notebook.

    import covtrack
    run = covtrack.simulate("base", {"run.steps": 20})     # covtrack run base --centralized
    run.metrics["cost_H"]          # metrics.csv as a pandas DataFrame, one row per step
    run.positions                  # positions.csv as a DataFrame, one row per (step, robot)
    run.trajectories("agents")     # (steps, agents, 2) numpy array, NaN where one was absent
    covtrack.simulate("base", {"run.steps": 20}, out=None)    # kept in memory, nothing written
    covtrack.simulate("base", mode="distributed", loss=0.2)  # covtrack run base --loss 0.2
    covtrack.compare(run, "runs/other").equal                 # covtrack compare
    study = covtrack.sweep("velocity", seeds="0-2", steps=20) # covtrack sweep velocity ...
    study.table                    # <name>.csv as a DataFrame: one row per case and seed
    covtrack.plot(study, formats="svg")                       # covtrack plot SWEEP_DIR
    covtrack.open_run(run.path), covtrack.resume("runs/x")    # covtrack resume runs/x

Each function goes through the code of its ``covtrack`` verb (the same checks, runners and run
directory), and takes the verb's flags as keyword arguments of the same names (``--step-timeout
S`` is ``step_timeout=S``; a ``--no-X`` flag is ``X=False``; ``--set`` is ``overrides``;
``--format`` is ``formats``), with the same defaults, but for one: ``simulate`` runs
centralised unless ``mode="distributed"`` (``covtrack run`` needs ``--centralized``).  A bad
argument raises ``UsageError`` (a ``ValueError``) whose message starts with the parameter's
name, as the CLI's line names the flag; a bad scenario file raises ``ScenarioError`` (its base
class) naming the file and key.  The options of a run reach the runners as one
``RunOptions`` (``supervisor.run.options``).  pandas (the ``supervisor`` extra) is imported
when a table is first asked for.
"""

from __future__ import annotations

import difflib
import html
import json
import math
import tempfile
import tomllib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

from covtrack.common.defaults import CONNECT_TIMEOUT_MS
from covtrack.common.scenario.schema import Scenario, ScenarioError, load
from covtrack.supervisor.preflight import UsageError
from covtrack.supervisor.run.options import FAULT_FLAGS, RunOptions

MODES = ("centralized", "distributed")
RERUN_MODES = (None, "file", "spawn", "serve", "connect", "off")
# keyword argument -> [faults] key: the fault flags of `covtrack run` (--fault-seed: fault_seed)
FAULT_PARAMS = {**{flag[2:].replace("-", "_"): key for flag, key, *_ in FAULT_FLAGS},
                "kill": "kill"}
_FINAL_SHOWN = ("targets_covered", "sum_dist_to_center", "cost_H", "connected")

__all__ = ["MODES", "Comparison", "Run", "RunOptions", "ScenarioError", "Sweep", "UsageError",
           "compare", "execute", "open_run", "plot", "resume", "simulate", "sweep"]


def _fault_items(faults: Mapping[str, object] | None,
                 flags: Mapping[str, object]) -> list[tuple[str, str]]:
    """``(parameter, --set item)`` of ``faults={"loss": 0.2}`` and of ``loss=0.2``."""
    items = [("faults", f"faults.{k}={json.dumps(v)}") for k, v in (faults or {}).items()]
    for name, value in flags.items():
        if name not in FAULT_PARAMS:
            close = difflib.get_close_matches(name, [*FAULT_PARAMS, "faults"], n=1)
            hint = f"; did you mean {close[0]}?" if close else ""
            raise UsageError(f"{name}: not a parameter of simulate{hint}")
        if value is not None:
            value = list(value) if name == "kill" and not isinstance(value, str) else value
            value = [value] if name == "kill" and isinstance(value, str) else value
            items.append((name, f"faults.{FAULT_PARAMS[name]}={json.dumps(value)}"))
    return items


def _override_items(overrides) -> list[tuple[str, str]]:
    """``{"run.steps": 20}`` / ``["run.steps=20"]`` as ``(parameter, --set item)``."""
    if overrides is None:
        return []
    if isinstance(overrides, Mapping):
        return [("overrides", f"{k}={json.dumps(v)}") for k, v in overrides.items()]
    if isinstance(overrides, str):
        raise UsageError(f"overrides: a mapping or a list of KEY=VALUE, got the string "
                         f"{overrides!r}")
    items = list(overrides)
    for item in items:
        if not isinstance(item, str) or "=" not in item:
            raise UsageError(f"overrides: expected KEY=VALUE, got {item!r}")
    return [("overrides", item) for item in items]


def _blamed(exc: ScenarioError, items: list[tuple[str, str]]) -> Exception:
    """The scenario's error, as a UsageError of the parameter whose item it names."""
    text = str(exc)
    for param, item in reversed(items):
        key = item.split("=", 1)[0].strip()
        if any(f"{key}{end}" in text for end in (":", "[", " ")):
            return UsageError(f"{param}: {text}")
    return exc


def load_scenario(scenario: str | Path | Scenario, overrides=None, faults=None,
                  **fault_flags) -> Scenario:
    """A Scenario from a file or a shipped scenario's name (``"base"``, as ``covtrack run``
    takes it), with ``--set``-style ``overrides`` and fault parameters; or ``scenario`` as
    given if it is a Scenario (then without overrides)."""
    return _load(scenario, [*_override_items(overrides), *_fault_items(faults, fault_flags)])


def _load(scenario: str | Path | Scenario, items: list[tuple[str, str]]) -> Scenario:
    from covtrack.supervisor import shipped

    if isinstance(scenario, Scenario):
        if items:
            raise UsageError(f"{items[0][0]}: overrides need a scenario file or name, not a "
                             "Scenario object")
        return scenario
    try:
        path = shipped.resolve(str(scenario))
    except ScenarioError as exc:
        raise UsageError(f"scenario: {exc}") from None
    try:
        return load(path, [item for _param, item in items])
    except ScenarioError as exc:
        raise _blamed(exc, items) from None


def execute(sc: Scenario, out: Path, options: RunOptions | None = None, *,
            mode: str = "centralized", run_id: str | None = None, **fields) -> dict:
    """Run ``sc`` into the run directory ``out`` with ``options`` (``fields``: RunOptions
    fields as keywords); return its summary.  ``covtrack run`` calls this too."""
    _choice("mode", mode, MODES)
    opts = RunOptions.of(options, **fields)
    if mode == "centralized":
        from covtrack.supervisor.run.central import run_centralized

        return run_centralized(sc, out, opts)
    from covtrack.supervisor.run.launch import run_distributed

    return run_distributed(sc, out, run_id or out.name, opts)


def _choice(param: str, value, allowed: tuple) -> None:
    if value not in allowed:
        shown = ", ".join(repr(a) for a in allowed)
        raise UsageError(f"{param}: expected one of {shown}, got {value!r}")


def _as_param(fn, *args, **kwargs) -> None:
    """A preflight check, its flag's name (``--step-timeout``) said as the parameter's."""
    try:
        fn(*args, **kwargs)
    except UsageError as exc:
        text = str(exc)
        if text.startswith("--"):
            flag, rest = text.split(":", 1)
            text = flag[2:].replace("-", "_") + ":" + rest
        raise UsageError(text) from None


def _check_run_args(a: dict) -> None:
    """The checks of ``covtrack run``'s flags, on ``simulate``'s keyword arguments."""
    from covtrack.supervisor import preflight

    _choice("mode", a["mode"], MODES)
    _choice("rerun", a["rerun"], RERUN_MODES)
    _choice("low_latency", a["low_latency"], (True, False, "auto"))
    if a["rerun_connect"] is not None and a["rerun"] != "connect":
        raise UsageError(f"rerun_connect: needs rerun='connect', got rerun={a['rerun']!r}")
    _as_param(preflight.run_id, a["run_id"], "run_id")
    _as_param(preflight.lease, a["lease_ms"])
    _as_param(preflight.timeout, "step_timeout", a["step_timeout"])
    _as_param(preflight.timeout, "connect_timeout_ms", a["connect_timeout_ms"], 1e-3)
    _as_param(preflight.readable_file, "zenoh_config", a["zenoh_config"])
    _as_param(preflight.launcher)
    _as_param(preflight.plots)
    if a["rerun"] == "connect":
        _as_param(preflight.viewer, a["rerun_connect"])
    if a["out"] is None and a["mode"] == "distributed":
        raise UsageError("out: None keeps a run in memory, which only a centralised run can (a "
                         "distributed run's processes log to its run directory, and "
                         "`covtrack resume` needs it); give a folder")


def simulate(scenario: str | Path | Scenario, overrides=None, *, mode: str = "centralized",
             out: str | Path | None = "runs", run_id: str | None = None,
             rerun: str | None = None, rerun_connect: str | None = None, progress: bool = True,
             step_timeout: float = 60.0, low_latency: bool | str = False,
             connect: str | None = None, connect_timeout_ms: int = CONNECT_TIMEOUT_MS,
             lease_ms: int | None = None, zenoh_config: str | None = None, open: bool = False,
             secret_file: str | None = None, faults: Mapping[str, object] | None = None,
             **fault_flags) -> Run:
    """``covtrack run SCENARIO``: run a scenario, return the ``Run`` it wrote to
    ``out/<run_id>`` (``out=None``: a centralised run kept in memory, nothing left on disk).

    ``scenario``: a file, a shipped scenario's name (``"base"``) or a Scenario; ``overrides``:
    ``{"agents.count": 8}`` or ``["agents.count=8"]`` (``--set``); ``faults``: ``{"loss": 0.2}``
    (the ``[faults]`` keys); ``fault_flags``: the fault flags of ``covtrack run`` by name
    (``loss``, ``latency_ms``, ``jitter_ms``, ``duplicate``, ``reorder``, ``fault_seed``,
    ``policy``, ``chaos_kill``, ``delivery``, ``deadline_ms``, ``max_age_steps``, ``kill`` a
    list of ``"agent:3@step:10"``); the rest as the flags of ``covtrack run`` say.
    """
    _check_run_args(locals())
    lease = [] if lease_ms is None else [("lease_ms", f"faults.lease_ms={lease_ms}")]
    sc = _load(scenario, [*_override_items(overrides), *_fault_items(faults, fault_flags),
                          *lease])
    from covtrack.supervisor.output.rundir import new_run_id
    from covtrack.supervisor.run.distributed import Timeouts

    opts = RunOptions(rerun=rerun, rerun_url=rerun_connect, progress=progress, connect=connect,
                      timeouts=Timeouts(step_s=step_timeout),
                      connect_timeout_ms=connect_timeout_ms, zenoh_config_file=zenoh_config,
                      low_latency=low_latency, open_run=open, secret_file=secret_file)
    run_id = run_id or new_run_id(sc.run.name)
    if out is None:
        return _in_memory(sc, run_id, opts)
    from covtrack.supervisor import preflight

    path = Path(out) / run_id
    _as_param(preflight.out_dir, Path(out), path, "out")
    if mode == "distributed":
        preflight.processes(sc, local_router=connect is None)
    execute(sc, path, opts, mode=mode, run_id=run_id)
    return open_run(path)


def _in_memory(sc: Scenario, run_id: str, opts: RunOptions) -> Run:
    """A centralised run in a temporary folder, read back whole, the folder removed."""
    import dataclasses

    opts = dataclasses.replace(opts, rerun="off")  # a recording needs a file or a viewer
    with tempfile.TemporaryDirectory(prefix="covtrack-") as tmp:
        path = Path(tmp) / run_id
        execute(sc, path, opts, mode="centralized", run_id=run_id)
        run = open_run(path)
        held = run.records()
    return Run(None, run.summary, run.steps, run.rows, name=run.name, held=held)


def sweep(sweep_file: str | Path, *, out: str | Path = "runs/sweeps",
          workers: int | None = None, distributed: bool = False, steps: int | None = None,
          seeds: Iterable[int] | str | None = None, overrides: Iterable[str] = (),
          limit: bool = True, progress: bool = True) -> Sweep:
    """``covtrack sweep SWEEP_FILE``: run a sweep file (or a shipped sweep's name,
    ``"velocity"``); the ``Sweep`` it wrote under ``out/<name>``.  ``seeds``: replicates,
    replacing the file's (``[0, 1, 2]`` or ``"0-2"``, as ``--seeds``); ``overrides``: ``--set``
    items for every case; ``limit=False`` is ``--no-limit``.  With ``workers`` > 1 (the
    default: one per CPU) the cases run in spawned processes, which import the calling script:
    a script needs the ``if __name__ == "__main__":`` guard."""
    import argparse

    from covtrack.supervisor import preflight
    from covtrack.supervisor.shipped import resolve
    from covtrack.supervisor.study import sweep as study

    if isinstance(seeds, str):
        try:
            seeds = study._seeds(seeds)
        except argparse.ArgumentTypeError as exc:
            raise UsageError(f"seeds: {exc}") from None
    _as_param(study._check_args, argparse.Namespace(workers=workers, distributed=distributed))
    try:
        path = resolve(str(sweep_file), "sweeps")
    except ScenarioError as exc:
        raise UsageError(f"sweep_file: {exc}") from None
    items = [("overrides", item) for _p, item in _override_items(list(overrides))]
    try:
        sw = study.load_sweep(path, steps, tuple(i for _p, i in items),
                              None if seeds is None else tuple(seeds))
    except ScenarioError as exc:
        raise _blamed(exc, items) from None
    _as_param(preflight.out_dir, Path(out), None, "out")
    summary = study.run_sweep(sw, Path(out), workers=workers, distributed=distributed,
                              progress=progress, limit=limit)
    return Sweep(Path(out) / sw.name, summary)


@dataclass(frozen=True)
class Comparison:
    """``covtrack compare A B``: ``equal`` if the step records agree (positions within
    ``tol``); ``differences``: one line each; ``parameters``: the scenario keys the two runs
    set differently (information: they do not make the runs unequal)."""

    equal: bool
    differences: list[str]
    parameters: list[str]

    def __bool__(self) -> bool:
        return self.equal

    def __repr__(self) -> str:
        what = "equal" if self.equal else f"{len(self.differences)} differences"
        return f"Comparison({what}, {len(self.parameters)} parameters differ)"


def compare(run_a: str | Path | Run, run_b: str | Path | Run, *, tol: float = 1e-9
            ) -> Comparison:
    """``covtrack compare RUN_A RUN_B [--tol M]`` on two run directories (or ``Run``s)."""
    from covtrack.supervisor.output.compare import compare_runs, parameter_differences

    if not (isinstance(tol, int | float) and math.isfinite(tol) and tol >= 0):
        raise UsageError(f"tol: must be a finite number >= 0, got {tol!r}")
    a, b = _run_dir("run_a", run_a), _run_dir("run_b", run_b)
    diffs = compare_runs(a, b, tol)
    return Comparison(not diffs, diffs, parameter_differences(a, b))


def _run_dir(param: str, run: str | Path | Run) -> Path:
    """The run directory a parameter names (a UsageError if there is none)."""
    path = run.path if isinstance(run, Run | Sweep) else Path(run)
    if path is None:
        raise UsageError(f"{param}: a run kept in memory (out=None) has no run directory")
    if not (path / "steps.jsonl").is_file() and not (path / "sweep.json").is_file():
        raise UsageError(f"{param}: {path}: not a run directory (no steps.jsonl)")
    return path


def plot(run_or_sweep: str | Path | Run | Sweep, formats: str | Iterable[str] = "png"
         ) -> list[Path]:
    """``covtrack plot RUN_OR_SWEEP --format ...``: a run's figures (or a sweep's curves and
    layouts) again, into its ``plots/``; the paths written, PNG first per figure.
    ``formats``: ``"png,pdf,svg"`` or a list; PNG is always written."""
    from covtrack.supervisor.output.figures_cli import replot

    path = _run_dir("run_or_sweep", run_or_sweep)
    try:
        return replot(path, formats)
    except ScenarioError:
        raise
    except ValueError as exc:
        raise UsageError(f"formats: {exc}") from None


def resume(run_dir: str | Path, *, rerun: str | None = None, progress: bool = True,
           low_latency: bool | str = False) -> Run:
    """``covtrack resume RUN_DIR``: continue a distributed run whose supervisor died."""
    from covtrack.supervisor.run.resume import resume as resume_run

    _choice("rerun", rerun, RERUN_MODES)
    _choice("low_latency", low_latency, (True, False, "auto"))
    path = _run_dir("run_dir", run_dir)
    resume_run(path, rerun=rerun, progress=progress, low_latency=low_latency)
    return open_run(path)


def open_run(path: str | Path) -> Run:
    """The run directory ``path`` as a ``Run`` (UsageError naming the file if it is not one)."""
    from covtrack.supervisor.output.rundir import read_metrics, read_steps

    path = Path(path)
    try:
        summary = json.loads((path / "summary.json").read_text(encoding="utf-8"))
        steps, rows = read_steps(path), read_metrics(path)
    except FileNotFoundError as exc:
        raise UsageError(f"path: {exc.filename}: no such file (not a run directory?)") from None
    except json.JSONDecodeError as exc:
        raise UsageError(f"path: {path / 'summary.json'}: not JSON ({exc})") from None
    return Run(path, summary, steps, rows, name=_run_name(path))


def _run_name(path: Path) -> str:
    try:
        with open(path / "scenario.toml", "rb") as f:
            return str(tomllib.load(f).get("run", {}).get("name", path.name))
    except (OSError, tomllib.TOMLDecodeError):
        return path.name


def _pandas(what: str):
    try:
        import pandas
    except ImportError:
        raise ImportError(f"{what} needs pandas (covtrack's supervisor extra): "
                          "pip install pandas") from None
    return pandas


def _final_text(final: dict) -> str:
    def shown(k, v):
        return f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}"
    return ", ".join(shown(k, final[k]) for k in _FINAL_SHOWN if k in final)


@dataclass(frozen=True, repr=False)
class Run:
    """A completed (or stopped) run: its summary, step records and metrics rows; ``path``
    None for a run kept in memory (``simulate(..., out=None)``)."""

    path: Path | None
    summary: dict
    steps: list[dict]
    rows: list[dict]
    name: str = ""
    held: list[dict] | None = field(default=None, compare=False)

    @property
    def outcome(self) -> str:
        return self.summary["outcome"]

    @property
    def mode(self) -> str:
        return self.summary["mode"]

    @property
    def final(self) -> dict:
        """The last step's metrics (summary.json ``final``)."""
        return self.summary.get("final") or {}

    @property
    def warnings(self) -> list[str]:
        return list(self.summary.get("warnings") or [])

    def __repr__(self) -> str:
        where = "in memory" if self.path is None else str(self.path)
        return (f"Run({self.name!r}, {self.mode}, {len(self.steps)} steps, {self.outcome}; "
                f"{_final_text(self.final)}; {where})")

    def _repr_html_(self) -> str:
        cells = [("scenario", self.name), ("mode", self.mode), ("steps", len(self.steps)),
                 ("outcome", self.outcome),
                 *((f"final {k}", self.final[k]) for k in _FINAL_SHOWN if k in self.final),
                 ("path", "in memory" if self.path is None else self.path),
                 *(("warning", w) for w in self.warnings)]
        rows = "".join(f"<tr><th style='text-align:left'>{html.escape(str(k))}</th>"
                       f"<td>{html.escape(str(v))}</td></tr>" for k, v in cells)
        return f"<table><caption>covtrack Run</caption>{rows}</table>"

    @property
    def metrics(self):
        """metrics.csv as a pandas DataFrame, one row per step, typed as docs/outputs.md says:
        int64 ``step`` and counts, bool ``connected``, float64 the rest (NaN where undefined;
        a column with an empty cell gets pandas' nullable ``Int64`` / ``boolean``)."""
        from covtrack.supervisor.output.tidy import column_type

        pd = _pandas("Run.metrics")
        cols = list(self.rows[0]) if self.rows else []
        frame = pd.DataFrame(self.rows, columns=cols)
        kinds = {}
        for c in cols:
            kind = column_type(c)
            empty = frame[c].isna().any()
            kinds[c] = {int: "Int64" if empty else "int64",
                        bool: "boolean" if empty else "bool"}.get(kind, "float64")
        return frame.astype(kinds)

    @property
    def positions(self):
        """positions.csv as a pandas DataFrame, one row per (step, agent or target): int64
        ``step`` and ``id``, str ``kind``, nullable ``Int64`` / ``boolean`` for the agent-only
        counts and flags and the target-only ``covered`` (``<NA>`` on the other kind's rows),
        float64 (NaN where empty) for the coordinates and ``heading``."""
        from covtrack.supervisor.output.tidy import POSITION_COLUMNS, POSITION_TYPES

        pd = _pandas("Run.positions")
        nullable = {int: "Int64", bool: "boolean", float: "float64", str: "str"}
        dtypes = {c: nullable[POSITION_TYPES.get(c, float)] for c in POSITION_COLUMNS}
        frame = pd.DataFrame(self.records(), columns=list(POSITION_COLUMNS))
        return frame.astype(dtypes | {"step": "int64", "id": "int64"})

    def trajectories(self, kind: str = "agents"):
        """``(steps, n, 2)`` numpy positions of ``kind`` ("agents" or "targets") by id; NaN
        where one was absent."""
        import numpy as np

        _choice("kind", kind, ("agents", "targets"))
        ids = sorted({it["id"] for rec in self.steps for it in rec[kind]})
        col = {i: n for n, i in enumerate(ids)}
        out = np.full((len(self.steps), len(ids), 2), math.nan)
        for k, rec in enumerate(self.steps):
            for it in rec[kind]:
                out[k, col[it["id"]]] = it["pos"]
        return out

    def records(self) -> list[dict]:
        """The long positions table (``positions.csv``): one dict per (step, agent or target),
        None where a cell is empty.  A run directory without the file (an older covtrack, or a
        run stopped before its first step) gets the same rows from ``steps.jsonl``."""
        from covtrack.supervisor.output.readers import read_positions
        from covtrack.supervisor.output.tidy import position_rows

        if self.held is not None:
            return self.held
        if self.path is not None and (self.path / "positions.csv").is_file():
            return read_positions(self.path)
        return [row for rec in self.steps for row in position_rows(rec, self.summary["params"])]

    def positions_table(self) -> dict:
        """``records()`` as columns: numpy arrays, int for ``step`` and ``id``, str for
        ``kind``, float for the rest (booleans as 1.0 / 0.0, NaN where a cell is empty)."""
        import numpy as np

        from covtrack.supervisor.output.tidy import POSITION_COLUMNS

        rows = self.records()
        fixed = {"step": int, "id": int, "kind": str}
        return {c: np.asarray([r[c] for r in rows], dtype=fixed[c]) if c in fixed else
                np.asarray([math.nan if r[c] is None else float(r[c]) for r in rows])
                for c in POSITION_COLUMNS}

    def to_pandas(self) -> dict:
        """``{"metrics": self.metrics, "positions": self.positions}``."""
        return {"metrics": self.metrics, "positions": self.positions}

    def plot(self, formats: str | Iterable[str] = "png") -> list[Path]:
        """``covtrack.plot(self, formats)``: this run's figures again, into ``plots/``."""
        return plot(self, formats)


@dataclass(frozen=True, repr=False)
class Sweep:
    """A finished sweep: its folder ``path`` and ``summary`` (sweep.json)."""

    path: Path
    summary: dict

    @property
    def name(self) -> str:
        return self.summary["sweep"]

    @property
    def cases(self) -> list[dict]:
        """sweep.json ``cases``: one per grid point and seed (``run_dir`` in ``path``)."""
        return self.summary["cases"]

    @property
    def warnings(self) -> list[str]:
        return list(self.summary.get("warnings") or [])

    @property
    def table(self):
        """``<name>.csv`` as a pandas DataFrame: one row per case and seed, a column per varied
        key (``true`` / ``false`` read as booleans)."""
        pd = _pandas("Sweep.table")
        return pd.read_csv(self.path / self.summary["table"], true_values=["true"],
                           false_values=["false"])

    def run(self, case: int) -> Run:
        """The run of case number ``case`` (an index into ``cases``)."""
        if not isinstance(case, int) or not -len(self.cases) <= case < len(self.cases):
            raise UsageError(f"case: an index into the {len(self.cases)} cases, got {case!r}")
        return open_run(self.path / self.cases[case]["run_dir"])

    def plot(self, formats: str | Iterable[str] = "png") -> list[Path]:
        return plot(self, formats)

    def __repr__(self) -> str:
        done = sum(c["outcome"] == "completed" for c in self.cases)
        seeds = (self.summary.get("replicates") or {}).get("seeds") or []
        return (f"Sweep({self.name!r}, {self.summary['mode']}, {len(self.cases)} cases "
                f"({done} completed), keys {', '.join(self.summary['keys'])}, "
                f"{len(seeds) or 1} seed(s), {self.summary['steps']} steps; {self.path})")

    def _repr_html_(self) -> str:
        head = (f"<p>covtrack Sweep <b>{html.escape(self.name)}</b>: {len(self.cases)} cases, "
                f"{html.escape(self.summary['mode'])}, {self.summary['steps']} steps, "
                f"{html.escape(str(self.path))}</p>")
        warn = "".join(f"<p>warning: {html.escape(w)}</p>" for w in self.warnings)
        try:
            return head + warn + self.table.to_html(max_rows=20)
        except ImportError:
            return head + warn
