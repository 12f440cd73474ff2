"""The Python API: run a scenario and read a run directory from a script or a notebook.

    import covtrack
    run = covtrack.simulate("scenarios/base.toml", overrides={"run.steps": 20})
    run.metrics["cost_H"]          # one value per step (numpy array)
    run.positions("agents")        # (steps, agents, 2) array, NaN where an agent was absent
    run.records()                  # positions.csv: one dict per (step, robot)
    run.positions_table()["x"]     # the same table as columns (numpy arrays)
    run.to_pandas()                # {"metrics": DataFrame, "positions": DataFrame} (needs pandas)
    run.plot(formats="png,pdf")    # its figures again, into run.path / "plots"
    again = covtrack.open_run(run.path)
    study = covtrack.sweep("scenarios/sweeps/velocity.toml", seeds=[0, 1], steps=20)
    covtrack.plot(study["path"], formats="svg")   # a sweep's curves and layouts again

``simulate`` goes through the same runner functions as ``covtrack run`` (``execute`` below is
what the CLI calls too), so an API run and a CLI run of one scenario write the same run
directory.  ``mode`` is ``"centralized"`` (one process, the reference) or ``"distributed"`` (one
process per robot over Zenoh).  pandas is optional: only ``to_pandas`` needs it.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

from covtrack.common.scenario.schema import Scenario, ScenarioError, load
from covtrack.supervisor.output.tidy import column_type

MODES = ("centralized", "distributed")


def _override_items(overrides: Mapping[str, object] | Iterable[str] | None,
                    faults: Mapping[str, object] | None) -> list[str]:
    """``{"run.steps": 20}`` / ``["run.steps=20"]`` and ``{"loss": 0.2}`` as ``--set`` items."""
    items: list[str] = []
    if isinstance(overrides, Mapping):
        items += [f"{k}={json.dumps(v)}" for k, v in overrides.items()]
    elif overrides is not None:
        items += list(overrides)
    items += [f"faults.{k}={json.dumps(v)}" for k, v in (faults or {}).items()]
    return items


def load_scenario(scenario: str | Path | Scenario, overrides=None, faults=None) -> Scenario:
    """A Scenario from a path (with ``--set``-style overrides) or as given."""
    items = _override_items(overrides, faults)
    if isinstance(scenario, Scenario):
        if items:
            raise ScenarioError("overrides need a scenario file, not a Scenario object")
        return scenario
    return load(scenario, items)


def execute(sc: Scenario, out: Path, *, mode: str = "centralized", run_id: str | None = None,
            rerun: str = "off", rerun_url: str | None = None, progress: bool = False,
            **distributed) -> dict:
    """Run ``sc`` into the run directory ``out``; return its summary (the CLI's path too)."""
    if mode not in MODES:
        raise ValueError(f"mode: expected one of {MODES}, got {mode!r}")
    if mode == "centralized":
        from covtrack.supervisor.run.central import run_centralized

        return run_centralized(sc, out, rerun=rerun, rerun_url=rerun_url, progress=progress)
    from covtrack.supervisor.run.launch import run_distributed

    return run_distributed(sc, out, run_id or out.name, rerun=rerun, rerun_url=rerun_url,
                           progress=progress, **distributed)


def simulate(scenario: str | Path | Scenario, overrides=None, *, mode: str = "centralized",
             faults: Mapping[str, object] | None = None, out: str | Path = "runs",
             run_id: str | None = None, rerun: str = "off", progress: bool = False,
             **distributed) -> Run:
    """Run a scenario and return the ``Run`` it wrote under ``out/<run_id>``.

    ``overrides``: ``{"agents.count": 8}`` or ``["agents.count=8"]`` (the CLI's ``--set``);
    ``faults``: ``{"loss": 0.2, "seed": 1}`` (the ``[faults]`` keys); ``distributed``: the
    keyword arguments of ``run_distributed`` (``connect``, ``timeouts``, ``low_latency`` ...).
    """
    from covtrack.supervisor.output.rundir import new_run_id

    sc = load_scenario(scenario, overrides, faults)
    path = Path(out) / (run_id or new_run_id(sc.run.name))
    execute(sc, path, mode=mode, run_id=path.name, rerun=rerun, progress=progress,
            **distributed)
    return open_run(path)


def sweep(sweep_file: str | Path, *, out: str | Path = "runs/sweeps", seeds=None,
          steps: int | None = None, overrides: Iterable[str] = (), workers: int | None = None,
          distributed: bool = False, limit: bool = True, progress: bool = False) -> dict:
    """Run a sweep file (``covtrack sweep``, the same code path); return its ``sweep.json``
    summary with ``"path"``, the sweep's output folder, added.  ``seeds``: replicates, replacing
    the file's ``replicates.seeds`` (``--seeds``); ``overrides``: ``--set`` items for every
    case.  ``covtrack.open_run(Path(s["path"]) / s["cases"][0]["run_dir"])`` opens a case.
    With ``workers`` > 1 (the default: one per CPU) the cases run in spawned processes, which
    import the calling script: a script needs the ``if __name__ == "__main__":`` guard."""
    from covtrack.supervisor.study.sweep import load_sweep, run_sweep

    sw = load_sweep(sweep_file, steps, tuple(overrides),
                    None if seeds is None else tuple(seeds))
    summary = run_sweep(sw, Path(out), workers=workers, distributed=distributed,
                        progress=progress, limit=limit)
    return {**summary, "path": str(Path(out) / sw.name)}


def plot(run_or_sweep: str | Path | Run, formats: str | Iterable[str] = "png") -> list[Path]:
    """Draw a run's figures (or a sweep folder's curves and layouts) again into its ``plots/``,
    as ``covtrack plot RUN_OR_SWEEP --format ...``; the paths written, PNG first per figure.
    ``formats``: ``"png,pdf,svg"`` or a list; PNG is always written."""
    from covtrack.supervisor.output.figures_cli import replot

    return replot(run_or_sweep.path if isinstance(run_or_sweep, Run) else run_or_sweep, formats)


def open_run(path: str | Path) -> Run:
    """The run directory ``path`` as a ``Run`` (ScenarioError naming the file if it is not one)."""
    from covtrack.supervisor.output.rundir import read_metrics, read_steps

    path = Path(path)
    try:
        summary = json.loads((path / "summary.json").read_text(encoding="utf-8"))
        steps, rows = read_steps(path), read_metrics(path)
    except FileNotFoundError as exc:
        raise ScenarioError(f"{exc.filename}: no such file (not a run directory?)") from None
    except json.JSONDecodeError as exc:
        raise ScenarioError(f"{path / 'summary.json'}: not JSON ({exc})") from None
    return Run(path, summary, steps, rows)


@dataclass(frozen=True)
class Run:
    """A completed (or stopped) run: its summary, step records and metrics rows."""

    path: Path
    summary: dict = field(repr=False)
    steps: list[dict] = field(repr=False)
    rows: list[dict] = field(repr=False)

    @property
    def outcome(self) -> str:
        return self.summary["outcome"]

    @property
    def metrics(self) -> dict:
        """Each metrics.csv column as a numpy array, one value per step: int for ``step`` and
        the counts, bool for ``connected``, float for the rest (an older run's file: float)."""
        import numpy as np

        cols = self.rows[0].keys() if self.rows else ()
        out = {}
        for c in cols:
            values = [r[c] for r in self.rows]
            kind = column_type(c)
            same = all(type(v) is kind for v in values)
            out[c] = np.asarray(values, dtype=kind if same else float)
        return out

    def positions(self, kind: str = "agents"):
        """``(steps, n, 2)`` positions of ``kind`` ("agents" or "targets") by id; NaN if absent."""
        import numpy as np

        if kind not in ("agents", "targets"):
            raise ValueError(f"kind: expected 'agents' or 'targets', got {kind!r}")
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

        if (self.path / "positions.csv").is_file():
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
        """``{"metrics": DataFrame, "positions": DataFrame}``; needs pandas.  The columns have
        the types of docs/outputs.md: int64 / bool / float64 metrics; in the positions, int64
        ``step`` and ``id``, pandas' nullable ``Int64`` and ``boolean`` for the agent-only
        counts and flags (``<NA>`` on a target's row), float64 (NaN where empty) for the
        coordinates and ``heading``."""
        try:
            import pandas as pd
        except ImportError:
            raise ImportError("Run.to_pandas needs pandas: pip install pandas") from None
        from covtrack.supervisor.output.tidy import POSITION_COLUMNS, POSITION_TYPES

        nullable = {int: "Int64", bool: "boolean", float: "float64", str: "str"}
        dtypes = {c: nullable[POSITION_TYPES.get(c, float)] for c in POSITION_COLUMNS}
        positions = pd.DataFrame(self.records(), columns=list(POSITION_COLUMNS))
        positions = positions.astype(dtypes | {"step": "int64", "id": "int64"})
        return {"metrics": pd.DataFrame(self.rows), "positions": positions}

    def plot(self, formats: str | Iterable[str] = "png") -> list[Path]:
        """``covtrack.plot(self, formats)``: this run's figures again, into ``plots/``."""
        return plot(self, formats)


def export(run: str | Path | Run, mcap: bool = True) -> Path:
    """Write a run directory as a ROS 2 bag, ``RUN/run.mcap`` (``covtrack export RUN --mcap``,
    the same code path; docs/ros2.md); returns its path.  Needs the ``ros2`` extra."""
    from covtrack.runtime.ros2 import require
    from covtrack.supervisor.ros2.bag import export_mcap

    if not mcap:
        raise ValueError("export: mcap=True is the one format")
    require("export(mcap=True)")
    return export_mcap(Path(run.path if isinstance(run, Run) else run))
