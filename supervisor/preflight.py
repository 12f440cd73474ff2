"""Checks of the command line before anything starts: no directory, no process, no session.

``covtrack run``, ``supervisor`` and ``sweep`` call these first; each failure is a
``UsageError`` (a ``ScenarioError``: the CLI prints it as one line ``covtrack: error: ...`` and
exits with status 2) naming the flag or file and the value.  Checked here: the run id
(``common.protocol.topics.check_run_id``; empty is an error), the timeouts (finite, > 0, at most
a day), ``--out`` (a directory, or one that can be created, and writable; not a finished run),
the number of processes of a local distributed run (at most ``MAX_LOCAL_PROCESSES`` agents +
targets, and what the machine allows: ``RLIMIT_NPROC`` and the cgroup's ``pids.max``), the
environment's ``COVTRACK_LAUNCHER`` (``fork`` or ``spawn``) and ``COVTRACK_PLOTS`` (``on`` or
``off``).  The scenario's own numbers are
checked by ``common.scenario.validate``.
"""

from __future__ import annotations

import math
import os
import resource
from pathlib import Path

from covtrack.common.protocol.topics import check_run_id
from covtrack.common.scenario.schema import MAX_LEASE_MS, Scenario, ScenarioError

MAX_LOCAL_PROCESSES = 500  # agents + targets of one distributed run on this machine
MAX_TIMEOUT_S = 86_400.0  # --step-timeout, --connect-timeout-ms: one day
TASKS_PER_PROCESS = 10  # threads of one agent/target/router process (measured: 9-10, 2 cores)


class UsageError(ScenarioError):
    """A command line that cannot run; one line naming the flag and the value."""


def run_id(value: str | None, flag: str = "--run-id") -> None:
    """A given run id must be a valid one (an empty one too: it is not replaced)."""
    if value is None:
        return
    try:
        check_run_id(value)
    except ValueError as exc:
        raise UsageError(f"{flag}: {exc}") from None


def timeout(flag: str, value: float | None, scale: float = 1.0) -> None:
    """``value`` (in seconds x ``scale``, e.g. 1e-3 for ms) finite, > 0 and at most a day."""
    if value is None:
        return
    if not math.isfinite(value) or value <= 0 or value * scale > MAX_TIMEOUT_S:
        top = MAX_TIMEOUT_S / scale
        raise UsageError(f"{flag}: must be a finite number > 0 and <= {top:.0f}, got {value}")


def single_endpoint(flag: str, values: list[str] | None) -> None:
    """The supervisor connects to one router: a second ``-e`` would be silently ignored."""
    if values and len(values) > 1:
        raise UsageError(f"{flag}: this command connects to one router, got {len(values)}: "
                         f"{', '.join(values)}")


def readable_file(flag: str, path: str | None) -> None:
    if path is not None and not (Path(path).is_file() and os.access(path, os.R_OK)):
        raise UsageError(f"{flag}: {path}: not a readable file")


def lease(value: int | None) -> None:
    """``--lease-ms`` (it sets ``faults.lease_ms``; named as the flag the user typed)."""
    if value is not None and not 100 <= value <= MAX_LEASE_MS:
        raise UsageError(f"--lease-ms: must be in [100, {MAX_LEASE_MS}], got {value}")


def run_flags(args) -> None:
    """The flags of ``covtrack run`` that the scenario does not check."""
    run_id(args.run_id)
    lease(args.lease_ms)
    timeout("--step-timeout", args.step_timeout)
    timeout("--connect-timeout-ms", args.connect_timeout_ms, 1e-3)
    single_endpoint("--connect", args.connect)
    readable_file("--zenoh-config", args.zenoh_config)
    launcher()
    plots()
    if args.rerun_connect is not None and args.rerun != "connect":
        raise UsageError(f"--rerun-connect: needs --rerun connect, got --rerun {args.rerun}")
    if args.rerun == "connect":
        viewer(args.rerun_connect)


def viewer(url: str | None) -> None:
    """``--rerun connect``: a viewer must be listening (else the run is not started)."""
    from covtrack.supervisor.output.viewer import DEFAULT_VIEWER_URL, viewer_unreachable

    why = viewer_unreachable(url)
    if why is not None:
        raise UsageError(f"--rerun connect: no Rerun viewer at {url or DEFAULT_VIEWER_URL} "
                         f"({why}); start one (`rerun`) or choose another --rerun mode")


def launcher() -> None:
    """``COVTRACK_LAUNCHER`` (how a local run starts its processes) is ``fork`` or ``spawn``."""
    from covtrack.runtime.forkclient import launcher as chosen

    try:
        chosen()
    except ValueError as exc:
        raise UsageError(str(exc)) from None


def plots() -> None:
    """``COVTRACK_PLOTS`` (plots at the end of a run) is ``on``, ``off`` or unset."""
    from covtrack.supervisor.output.extras import plots_wanted

    try:
        plots_wanted()
    except ValueError as exc:
        raise UsageError(str(exc)) from None


def supervisor_flags(args) -> None:
    """The flags of ``covtrack supervisor``; then ``out_dir`` with the run's directory."""
    run_id(args.run_id)
    lease(args.lease_ms)
    timeout("--connect-timeout-ms", args.connect_timeout_ms, 1e-3)
    timeout("--process-timeout", args.process_timeout)
    single_endpoint("--connect", args.connect)
    readable_file("--zenoh-config", args.zenoh_config)
    plots()
    if args.rerun == "connect":
        viewer(None)
    out_dir(Path(args.out), Path(args.out) / args.run_id)


def out_dir(out: Path, run_dir: Path | None = None, flag: str = "--out") -> None:
    """``out`` is a writable directory or can be created; ``run_dir`` (in it) is no run yet."""
    probe = Path(os.path.abspath(out))
    if probe.exists():
        if not probe.is_dir():
            raise UsageError(f"{flag}: {out}: is a file, not a directory")
        if not os.access(probe, os.W_OK | os.X_OK):
            raise UsageError(f"{flag}: {out}: the directory is not writable")
    else:
        parent = probe.parent
        while not parent.exists():
            parent = parent.parent
        if not parent.is_dir():
            raise UsageError(f"{flag}: {out}: cannot be created: {parent} is a file")
        if not os.access(parent, os.W_OK | os.X_OK):
            raise UsageError(f"{flag}: {out}: cannot be created: {parent} is not writable")
    holds_run_dirs(probe, out, flag)
    if run_dir is not None and (run_dir / "steps.jsonl").exists():
        raise UsageError(f"{flag}: {run_dir}: a run directory already exists there (pick "
                         "another --run-id, or `covtrack resume` it)")


def holds_run_dirs(probe: Path, out: Path, flag: str = "--out") -> None:
    """A folder can be made where ``out`` is (or in it): a probe folder is made in the nearest
    existing one and removed at once (``/proc``, ``/sys`` and read-only file systems refuse
    it, though their permission bits may say writable)."""
    import tempfile

    where = probe
    while not where.exists():
        where = where.parent
    try:
        os.rmdir(tempfile.mkdtemp(prefix=".covtrack-probe-", dir=where))
    except OSError as exc:
        raise UsageError(f"{flag}: {out}: cannot hold a run directory: "
                         f"{exc.strerror or exc}") from None


def processes(sc: Scenario, local_router: bool = True) -> None:
    """A distributed run starts one process per agent and per target (and a router)."""
    n = sc.n_agents + sc.n_targets
    if n > MAX_LOCAL_PROCESSES:
        raise UsageError(f"{sc.source}: agents + targets = {n}: a distributed run starts one "
                         f"process each, at most {MAX_LOCAL_PROCESSES} (--centralized runs it "
                         "in one process)")
    problem = machine_limit((n + int(local_router)) * TASKS_PER_PROCESS, _limits())
    if problem:
        raise UsageError(f"{sc.source}: agents + targets = {n}: {problem}")


def machine_limit(tasks: int, limits: list[tuple[str, int, int]]) -> str | None:
    """The first limit ``(name, limit, in use)`` that ``tasks`` more tasks would exceed."""
    for name, limit, used in limits:
        if used + tasks > limit:
            return (f"the run needs about {tasks} more tasks ({TASKS_PER_PROCESS} threads per "
                    f"process), but {name} = {limit} and {used} are in use")
    return None


def _limits() -> list[tuple[str, int, int]]:
    """RLIMIT_NPROC (not enforced for root) and the cgroup's pids.max, where they are set."""
    out = []
    soft, _hard = resource.getrlimit(resource.RLIMIT_NPROC)
    if soft != resource.RLIM_INFINITY and os.geteuid() != 0:
        out.append(("RLIMIT_NPROC (ulimit -u)", soft, _user_tasks(os.getuid())))
    pids = _cgroup_pids()
    if pids is not None:
        out.append(pids)
    return out


def _user_tasks(uid: int) -> int:
    """Threads of every process of ``uid`` (what RLIMIT_NPROC counts)."""
    total = 0
    for status in Path("/proc").glob("[0-9]*/status"):
        try:
            lines = dict(ln.split(":", 1) for ln in status.read_text().splitlines() if ":" in ln)
            if int(lines["Uid"].split()[0]) == uid:
                total += int(lines["Threads"])
        except (OSError, KeyError, ValueError):
            continue
    return total


def _cgroup_pids(cgroup: Path = Path("/proc/self/cgroup"),
                 root: Path = Path("/sys/fs/cgroup")) -> tuple[str, int, int] | None:
    """``(path of pids.max, limit, pids.current)`` of this process's cgroup (v2 or v1)."""
    try:
        lines = cgroup.read_text().splitlines()
    except OSError:
        return None
    for line in lines:
        _n, controllers, rel = line.split(":", 2)
        if controllers not in ("", "pids"):
            continue
        base = root / ("pids" if controllers == "pids" else "")
        folder = base / rel.lstrip("/")
        try:
            text = (folder / "pids.max").read_text().strip()
            if text != "max":
                current = int((folder / "pids.current").read_text())
                return (str(folder / "pids.max"), int(text), current)
        except (OSError, ValueError):
            continue
    return None
