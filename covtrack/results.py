"""What the Python API (``covtrack.api``) returns: ``Run`` (a run directory, or a run kept in
memory), ``Sweep`` (a sweep's folder) and ``Comparison`` (``covtrack compare``'s result), with
their tables as pandas DataFrames (pandas imported when a table is first asked for)."""

from __future__ import annotations

import html
import json
import math
import tomllib
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

from covtrack.arguments import UsageError, choice

_FINAL_SHOWN = ("targets_covered", "sum_dist_to_center", "cost_H", "connected")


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


def read_run(path: str | Path) -> Run:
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


def run_dir(param: str, run: str | Path | Run | Sweep) -> Path:
    """The run (or sweep) directory a parameter names (a UsageError if there is none)."""
    path = run.path if isinstance(run, Run | Sweep) else Path(run)
    if path is None:
        raise UsageError(f"{param}: a run kept in memory (out=None) has no run directory")
    if not (path / "steps.jsonl").is_file() and not (path / "sweep.json").is_file():
        raise UsageError(f"{param}: {path}: not a run directory (no steps.jsonl)")
    return path


def replot(run_or_sweep: str | Path | Run | Sweep, formats: str | Iterable[str],
           **options) -> list[Path]:
    """``covtrack.plot``: the figures of a run or sweep drawn again; the paths written.
    ``options``: ``figures_cli.replot``'s (``style``, ``width``, ``animate``, ``max_frames``,
    ``progress``)."""
    from covtrack.common.scenario.schema import ScenarioError
    from covtrack.supervisor.output.figures_cli import replot as draw

    path = run_dir("run_or_sweep", run_or_sweep)
    try:
        return draw(path, formats, **options)
    except ScenarioError:
        raise
    except ValueError as exc:
        raise UsageError(f"formats: {exc}") from None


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

        choice("kind", kind, ("agents", "targets"))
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
        return replot(self, formats)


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
        key, typed as ``supervisor.study.sweep_table.column_types`` says (docs/studies.md)."""
        _pandas("Sweep.table")
        from covtrack.supervisor.study.sweep_table import read_table

        return read_table(self.path)

    def run(self, case: int) -> Run:
        """The run of case number ``case`` (an index into ``cases``)."""
        if not isinstance(case, int) or not -len(self.cases) <= case < len(self.cases):
            raise UsageError(f"case: an index into the {len(self.cases)} cases, got {case!r}")
        return read_run(self.path / self.cases[case]["run_dir"])

    def plot(self, formats: str | Iterable[str] = "png") -> list[Path]:
        return replot(self, formats)

    def __getitem__(self, key: str):
        """A key of sweep.json, or ``"path"``: the folder as a string."""
        return str(self.path) if key == "path" else self.summary[key]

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
