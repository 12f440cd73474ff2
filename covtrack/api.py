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
    covtrack.simulate("base", ros2=True)   # covtrack run base --centralized --ros2 (docs/ros2.md)
    covtrack.export(run)                   # covtrack export RUN_DIR --mcap: RUN_DIR/run.mcap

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

import math
import tempfile
from collections.abc import Iterable, Mapping
from pathlib import Path

from covtrack.arguments import (
    MODES,
    RERUN_MODES,
    UsageError,
    as_param,
    blamed,
    check_ros2,
    check_run_args,
    choice,
    fault_items,
    override_items,
)
from covtrack.common.defaults import CONNECT_TIMEOUT_MS
from covtrack.common.scenario.schema import Scenario, ScenarioError, load
from covtrack.results import Comparison, Run, Sweep, read_run, replot
from covtrack.results import run_dir as _run_dir
from covtrack.supervisor.run.options import RunOptions

__all__ = ["MODES", "Comparison", "Run", "RunOptions", "ScenarioError", "Sweep", "UsageError",
           "compare", "execute", "export", "open_run", "plot", "resume", "scenarios", "simulate",
           "sweep", "view"]


def load_scenario(scenario: str | Path | Scenario, overrides=None, faults=None,
                  **fault_flags) -> Scenario:
    """A Scenario from a file or a shipped scenario's name (``"base"``, as ``covtrack run``
    takes it), with ``--set``-style ``overrides`` and fault parameters; or ``scenario`` as
    given if it is a Scenario (then without overrides)."""
    return _load(scenario, [*override_items(overrides), *fault_items(faults, fault_flags)])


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
        raise blamed(exc, items) from None


def execute(sc: Scenario, out: Path, options: RunOptions | None = None, *,
            mode: str = "centralized", run_id: str | None = None, **fields) -> dict:
    """Run ``sc`` into the run directory ``out`` with ``options`` (``fields``: RunOptions
    fields as keywords); return its summary.  ``covtrack run`` calls this too."""
    choice("mode", mode, MODES)
    opts = RunOptions.of(options, **fields)
    if mode == "centralized":
        from covtrack.supervisor.run.central import run_centralized

        return run_centralized(sc, out, opts)
    from covtrack.supervisor.run.launch import run_distributed

    return run_distributed(sc, out, run_id or out.name, opts)


def simulate(scenario: str | Path | Scenario, overrides=None, *, mode: str = "centralized",
             out: str | Path | None = "runs", run_id: str | None = None,
             rerun: str | None = None, rerun_connect: str | None = None, progress: bool = True,
             step_timeout: float = 60.0, low_latency: bool | str = False,
             connect: str | None = None, connect_timeout_ms: int = CONNECT_TIMEOUT_MS,
             lease_ms: int | None = None, zenoh_config: str | None = None, open: bool = False,
             secret_file: str | None = None, ros2: bool = False, ros2_range: str | None = None,
             faults: Mapping[str, object] | None = None, **fault_flags) -> Run:
    """``covtrack run SCENARIO``: run a scenario, return the ``Run`` it wrote to
    ``out/<run_id>`` (``out=None``: a centralised run kept in memory, nothing left on disk).

    ``scenario``: a file, a shipped scenario's name (``"base"``) or a Scenario; ``overrides``:
    ``{"agents.count": 8}`` or ``["agents.count=8"]`` (``--set``); ``faults``: ``{"loss": 0.2}``
    (the ``[faults]`` keys); ``fault_flags``: the fault flags of ``covtrack run`` by name
    (``loss``, ``latency_ms``, ``jitter_ms``, ``duplicate``, ``reorder``, ``fault_seed``,
    ``policy``, ``chaos_kill``, ``delivery``, ``deadline_ms``, ``max_age_steps``, ``kill`` a
    list of ``"agent:3@step:10"``); ``ros2``: mirror every step on ROS 2 topics, in either mode
    (``--ros2``, docs/ros2.md; needs the ``ros2`` extra); the rest as the flags of ``covtrack
    run`` say.
    """
    check_run_args(locals())
    lease = [] if lease_ms is None else [("lease_ms", f"faults.lease_ms={lease_ms}")]
    reach = [] if ros2_range is None else [("ros2_range", f'ros2.range="{ros2_range}"')]
    sc = _load(scenario, [*override_items(overrides), *fault_items(faults, fault_flags),
                          *lease, *reach])
    check_ros2(sc, ros2=ros2, ros2_range=ros2_range, mode=mode)
    from covtrack.supervisor.output.rundir import new_run_id
    from covtrack.supervisor.run.distributed import Timeouts

    opts = RunOptions(rerun=rerun, rerun_url=rerun_connect, progress=progress, connect=connect,
                      timeouts=Timeouts(step_s=step_timeout),
                      connect_timeout_ms=connect_timeout_ms, zenoh_config_file=zenoh_config,
                      low_latency=low_latency, open_run=open, secret_file=secret_file,
                      ros2=ros2)
    run_id = run_id or new_run_id(sc.run.name)
    if out is None:
        return _in_memory(sc, run_id, opts)
    from covtrack.supervisor import preflight

    path = Path(out) / run_id
    as_param(preflight.out_dir, Path(out), path, "out")
    if mode == "distributed":
        preflight.processes(sc, local_router=connect is None)
    execute(sc, path, opts, mode=mode, run_id=run_id)
    return open_run(path)


def _in_memory(sc: Scenario, run_id: str, opts: RunOptions) -> Run:
    """A centralised run in a temporary folder, read back whole, the folder removed."""
    import dataclasses

    opts = dataclasses.replace(opts, rerun="off", plots=False)  # figures and a recording need
    # files or a viewer: a run kept in memory has neither
    with tempfile.TemporaryDirectory(prefix="covtrack-") as tmp:
        path = Path(tmp) / run_id
        execute(sc, path, opts, mode="centralized", run_id=run_id)
        run = open_run(path)
        held = run.records()
    return Run(None, run.summary, run.steps, run.rows, name=run.name, held=held)


def sweep(sweep_file: str | Path, *, out: str | Path = "runs/sweeps",
          workers: int | None = None, distributed: bool = False, steps: int | None = None,
          seeds: Iterable[int] | str | None = None, overrides: Iterable[str] | Mapping = (),
          limit: bool = True, progress: bool = True, dask=None,
          resume: bool = False) -> Sweep:
    """``covtrack sweep SWEEP_FILE``: run a sweep file (or a shipped sweep's name,
    ``"velocity"``); the ``Sweep`` it wrote under ``out/<name>``.  ``seeds``: replicates,
    replacing the file's (``[0, 1, 2]`` or ``"0-2"``, as ``--seeds``); ``overrides``: ``--set``
    items for every case; ``limit=False`` is ``--no-limit``.  With ``workers`` > 1 (the
    default: one per CPU) the cases run in spawned processes, which import the calling script:
    a script needs the ``if __name__ == "__main__":`` guard.  ``dask``: run the cases on a
    Dask cluster: a scheduler address, ``"local"`` (a LocalCluster of ``workers`` processes)
    or a ``distributed.Client`` (``--dask``); ``resume=True``: continue the interrupted sweep
    of this file in ``out`` (``--resume``)."""
    import argparse

    from covtrack.supervisor import preflight
    from covtrack.supervisor.shipped import resolve
    from covtrack.supervisor.study import sweep as study
    from covtrack.supervisor.study import sweep_cli

    if isinstance(seeds, str):
        try:
            seeds = sweep_cli.parse_seeds(seeds)
        except argparse.ArgumentTypeError as exc:
            raise UsageError(f"seeds: {exc}") from None
    as_param(sweep_cli.check_args, argparse.Namespace(
        sweep_file=sweep_file, resume=None, dask=None if dask is None else str(dask),
        workers=workers, distributed=distributed))
    try:
        path = resolve(str(sweep_file), "sweeps")
    except ScenarioError as exc:
        raise UsageError(f"sweep_file: {exc}") from None
    items = override_items(overrides)
    try:
        sw = study.load_sweep(path, steps, tuple(i for _p, i in items),
                              None if seeds is None else tuple(seeds))
    except ScenarioError as exc:
        raise blamed(exc, items) from None
    as_param(preflight.out_dir, Path(out), None, "out")
    summary = study.run_sweep(sw, Path(out), workers=workers, distributed=distributed,
                              progress=progress, limit=limit, dask=dask, resume=resume)
    return Sweep(Path(out) / sw.name, summary)


def compare(run_a: str | Path | Run, run_b: str | Path | Run, *, tol: float = 1e-9
            ) -> Comparison:
    """``covtrack compare RUN_A RUN_B [--tol M]`` on two run directories (or ``Run``s)."""
    from covtrack.supervisor.output.compare import compare_runs, parameter_differences

    if not (isinstance(tol, int | float) and math.isfinite(tol) and tol >= 0):
        raise UsageError(f"tol: must be a finite number >= 0, got {tol!r}")
    a, b = _run_dir("run_a", run_a), _run_dir("run_b", run_b)
    diffs = compare_runs(a, b, tol)
    return Comparison(not diffs, diffs, parameter_differences(a, b))


def plot(run_or_sweep: str | Path | Run | Sweep, formats: str | Iterable[str] = "png", *,
         style: str = "paper", width: float | None = None, animate: bool = False,
         max_frames: int | None = None, progress: bool = False) -> list[Path]:
    """``covtrack plot RUN_OR_SWEEP --format ... --style ... --width ... [--animate]``: a
    run's figures (or a sweep's curves and layouts) again, into its ``plots/``; the paths
    written, PNG first per figure.  ``formats``: ``"png,pdf,svg"`` or a list; PNG is always
    written.  ``style``: "paper" (no titles, one column wide) or "report"; ``width`` in
    inches; ``animate``: a run's ``plots/run.gif`` (and ``run.mp4`` with ffmpeg) instead,
    at most ``max_frames`` frames."""
    choice("style", style, ("paper", "report"))
    if width is not None and not (isinstance(width, int | float) and width > 0):
        raise UsageError(f"width: inches, a number above 0, got {width!r}")
    return replot(run_or_sweep, formats, style=style, width=width, animate=animate,
                  max_frames=max_frames, progress=progress)


def resume(run_dir: str | Path, *, rerun: str | None = None, progress: bool = True,
           low_latency: bool | str = False) -> Run:
    """``covtrack resume RUN_DIR``: continue a distributed run whose supervisor died."""
    from covtrack.supervisor.run.resume import resume as resume_run

    choice("rerun", rerun, RERUN_MODES)
    choice("low_latency", low_latency, (True, False, "auto"))
    path = _run_dir("run_dir", run_dir)
    resume_run(path, rerun=rerun, progress=progress, low_latency=low_latency)
    return open_run(path)


def scenarios(*, sweeps: bool = False) -> dict[str, Path]:
    """``covtrack scenarios``: ``{name: file}`` of the shipped scenarios (``sweeps=True``: the
    shipped sweeps), the names ``simulate`` and ``sweep`` take."""
    from covtrack.supervisor.shipped import shipped

    return {name: Path(path) for name, path in shipped("sweeps" if sweeps else "").items()}


def view(run: str | Path | Run) -> bool:
    """``covtrack view RUN_DIR``: open the run's Rerun recording in the viewer; True if it was
    launched (False: no display here, and what to do instead is printed)."""
    from covtrack.supervisor.output.viewer import view as open_viewer

    path = _run_dir("run", run)
    if not (path / "recording.rrd").is_file():
        raise UsageError(f"run: {path}: no Rerun recording (recording.rrd; rerun='off'?)")
    return open_viewer(path) == 0


def export(run: str | Path | Run, mcap: bool = True) -> Path:
    """``covtrack export RUN_DIR --mcap``: write the run directory as a ROS 2 bag,
    ``RUN_DIR/run.mcap`` (docs/ros2.md); its path.  Needs the ``ros2`` extra."""
    from covtrack.runtime.ros2 import Ros2Unavailable, require

    if mcap is not True:
        raise UsageError(f"mcap: True is the one format (RUN_DIR/run.mcap), got {mcap!r}")
    path = _run_dir("run", run)
    try:
        require("mcap")
    except Ros2Unavailable as exc:
        raise UsageError(str(exc)) from None
    from covtrack.supervisor.ros2.bag import export_mcap

    return export_mcap(path)


def open_run(path: str | Path) -> Run:
    """The run directory ``path`` as a ``Run`` (UsageError naming the file if it is not one)."""
    return read_run(path)
