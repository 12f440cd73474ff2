"""The run directory, the output contract other tools read (docs/outputs.md documents it).

``runs/<run_id>/``: ``scenario.toml`` (every default filled in), ``steps.jsonl`` (one record per
completed step, appended and flushed), ``metrics.csv`` (one row per step), ``positions.csv``
(one row per step and robot, ``tidy``), ``summary.json``, ``recording.rrd``, ``plots/*.png`` and
``.lock``.  Files are append-only while a run goes on, so a crashed supervisor loses no
completed step.

One writer per run directory: the writer (``covtrack run``, ``supervisor``, ``resume``) holds an
exclusive ``flock(2)`` on ``.lock`` for the run's whole life (``RunLock``); a second one is
refused before it touches anything.  The kernel drops the lock when its holder dies, so a
crashed supervisor never leaves a stale lock.  Each line (a step record, a metrics row) goes to
the file as one ``write`` of the whole line; if the write fails (disk full, file size limit) the
file is cut back to its last complete line and ``RunWriteError`` names the file.
"""

from __future__ import annotations

import csv
import errno
import fcntl
import json
import os
import secrets
import time
from pathlib import Path

from covtrack.common.metrics import REGISTRY
from covtrack.common.protocol.messages import PROTOCOL_TYPES
from covtrack.common.scenario import schema as scn
from covtrack.supervisor.output.readers import read_metrics, read_steps  # noqa: F401 - re-exported
from covtrack.supervisor.output.tidy import POSITION_COLUMNS, csv_line, strict_json

MESSAGE_KINDS = tuple(t.KIND for t in PROTOCOL_TYPES)
COLUMNS = ("step", *REGISTRY, "divergence_m", "boundary_agents", "rects_sent", "rects_received",
           "rects_to_non_boundary",
           *(f"msgs_{k}" for k in MESSAGE_KINDS), "msgs_acks", "msgs_retransmitted",
           "msgs_lost", "msgs_stale", "msgs_rejected", "step_wall_ms",
           *(f"msgs_rejected_{r}" for r in ("mac", "key", "decode", "stale")))
MESSAGE_COLUMNS = tuple(c for c in COLUMNS if c.startswith(("msgs_", "rects_")))
LOCK_NAME = ".lock"


class RunDirBusy(scn.ScenarioError):
    """Another process holds the run directory's lock (a bad input: exit status 2)."""


class RunWriteError(RuntimeError):
    """A file of the run directory could not be written (disk full, no permission, ...)."""


def new_run_id(name: str) -> str:
    return f"{name}-{time.strftime('%Y%m%d-%H%M%S')}-{secrets.token_hex(2)}"


def metric_columns(mode: str) -> tuple[str, ...]:
    """metrics.csv's columns for a run of ``mode``: every one of ``COLUMNS`` for a distributed
    run; a centralised run sends no messages, so it has no ``MESSAGE_COLUMNS`` (``msgs_*``,
    ``rects_*``), which would be 0 at every step."""
    if mode == "centralized":
        return tuple(c for c in COLUMNS if c not in MESSAGE_COLUMNS)
    return COLUMNS


def _header(path: Path) -> tuple[str, ...] | None:
    """The header line of an existing CSV file (None if it has none)."""
    try:
        with open(path, newline="", encoding="utf-8") as f:
            first = f.readline()
    except (OSError, UnicodeDecodeError):
        return None
    return tuple(next(csv.reader([first]), [])) or None


def summary_params(sc: scn.Scenario, params) -> dict:
    """The ``params`` block of summary.json (the s actually used, etc.)."""
    return {
        "sensing_radius_m": params.sensing_radius,
        "sensing_radius_requested_m": sc.agents.sensing_radius_m,
        "sensing_reduced": params.sensing_reduced,
        "comm_radius_m": params.comm_radius,
        "method": params.method,
        "area": list(params.area) if params.area is not None else None,
        "density_sigma2": params.sigma2,
        "link_radius_m": params.link_radius,
        "safety_radius_m": params.safety_radius,
        "kinematics": sc.agents.kinematics,
        "steps": sc.run.steps,
        "n_agents": sc.n_agents,
        "n_targets": sc.n_targets,
        "seed": sc.run.seed,
    }


def write_error(path: Path, exc: OSError) -> RunWriteError:
    """The one line for a failed write of ``path``: "disk full writing PATH: ..." for ENOSPC."""
    full = exc.errno in (errno.ENOSPC, errno.EDQUOT)
    return RunWriteError(f"{'disk full writing' if full else 'cannot write'} {path}: {exc}")


def _raw_write(fd: int, data: bytes) -> int:
    """``os.write`` (one place, so that tests can make it fail like a full disk)."""
    return os.write(fd, data)


class LineFile:
    """An append-only file written one whole line at a time, never left with a torn line."""

    def __init__(self, path: Path):
        self.path = Path(path)
        try:
            self.fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        except OSError as exc:
            raise write_error(self.path, exc) from exc

    def write(self, text: str, sync: bool = True) -> None:
        """Append ``text`` (whole lines) with one ``write``; on failure cut the file back."""
        data = text.encode("utf-8")
        start = os.fstat(self.fd).st_size  # one writer (the lock), so this is the end
        try:
            done = 0
            while done < len(data):  # a short write happens only at a limit; the next raises
                done += _raw_write(self.fd, data[done:])
            if sync:
                os.fsync(self.fd)
        except OSError as exc:
            self.cut(start)
            raise write_error(self.path, exc) from exc

    def cut(self, size: int) -> None:
        """Truncate to ``size`` bytes (best effort: the disk may be full)."""
        try:
            os.ftruncate(self.fd, size)
        except OSError:
            pass

    def size(self) -> int:
        return os.fstat(self.fd).st_size

    def close(self) -> None:
        if self.fd >= 0:
            os.close(self.fd)
            self.fd = -1


class RunLock:
    """An exclusive ``flock`` on ``RUN_DIR/.lock``, held by the run directory's one writer.

    Taken at once (never waits): if another process holds it, ``RunDirBusy`` names that
    process, and nothing was written.  The file holds the holder's pid; it is never removed
    (removing it would let two writers lock two different files).
    """

    def __init__(self, run_dir: Path):
        self.run_dir = Path(run_dir)
        self.path = self.run_dir / LOCK_NAME
        try:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
        except OSError as exc:
            raise write_error(self.path, exc) from exc
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip()
            os.close(fd)
            raise RunDirBusy(f"{self.run_dir}: another covtrack process "
                             f"{f'(pid {holder}) ' if holder else ''}is writing this run "
                             f"directory (it holds {self.path})") from None
        self._fd = fd
        try:
            os.ftruncate(fd, 0)
            os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        except OSError:
            pass  # the pid is only informative; the lock is held all the same

    @property
    def held(self) -> bool:
        return self._fd >= 0

    def release(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)  # closing the only descriptor drops the flock
            self._fd = -1


class RunDir:
    """Writer of one run directory (the holder of its lock until ``finish``/``close``).

    ``columns``: metrics.csv's columns (``metric_columns`` of the run's mode); a resumed run
    keeps the header its metrics.csv already has."""

    def __init__(self, path: Path, sc: scn.Scenario | None = None, *, resume: bool = False,
                 lock: RunLock | None = None, columns: tuple[str, ...] = COLUMNS):
        self.path = Path(path)
        self.columns = tuple(columns)
        self._refuse_existing(resume)  # before anything is made or locked
        if lock is None:
            try:
                self.path.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise write_error(self.path, exc) from exc
            lock = RunLock(self.path)
        self.lock = lock
        self._refuse_existing(resume)  # again, now that no other writer can start
        try:
            (self.path / "plots").mkdir(exist_ok=True)
            if sc is not None and not resume:
                (self.path / "scenario.toml").write_text(scn.dumps(sc))
        except OSError as exc:
            self.lock.release()
            raise write_error(self.path, exc) from exc
        header = _header(self.path / "metrics.csv")  # a resumed run's: kept as it is
        self.columns = header or self.columns
        new_csv = header is None
        new_positions = not (self.path / "positions.csv").exists()
        try:
            self._steps = LineFile(self.path / "steps.jsonl")
            self._csv = LineFile(self.path / "metrics.csv")
            self._pos = LineFile(self.path / "positions.csv")
            if new_csv:
                self._csv.write(csv_line(self.columns))
            if new_positions:
                self._pos.write(csv_line(POSITION_COLUMNS))
        except RunWriteError:
            self.lock.release()
            raise

    def _refuse_existing(self, resume: bool) -> None:
        if not resume and (self.path / "steps.jsonl").exists():
            raise scn.ScenarioError(f"{self.path}: a run directory already exists there "
                                    "(pick another --run-id, or `covtrack resume` it)")

    def append(self, record: dict, row: dict, positions: str = "") -> None:
        """Write one completed step and fsync it: the metrics row first, then its positions
        rows (``positions``: CSV lines, ``tidy.position_lines``), then the record, so
        ``steps.jsonl`` is the commit point — after a crash metrics.csv and positions.csv hold
        every recorded step (maybe one more, which ``covtrack resume`` cuts).  If the step
        cannot be written whole (a full disk, Ctrl-C in between), the three files are cut back
        to the steps before."""
        files = (self._csv, self._pos, self._steps)
        sizes = [f.size() for f in files]
        try:
            self._csv.write(csv_line(row.get(k, 0) for k in self.columns))
            self._pos.write(positions)
            self._steps.write(json.dumps(record, separators=(",", ":")) + "\n")
        except BaseException:
            for f, size in zip(files, sizes, strict=True):
                f.cut(size)
            raise

    def rewrite_positions(self, text: str) -> None:
        """Replace positions.csv by the header and ``text`` (``covtrack resume``: the rows of
        the complete records, so a cut or missing file agrees with steps.jsonl again)."""
        path, tmp = self.path / "positions.csv", self.path / "positions.csv.tmp"
        try:
            tmp.write_text(csv_line(POSITION_COLUMNS) + text, encoding="utf-8")
            tmp.replace(path)
        except OSError as exc:
            _remove(tmp)
            raise write_error(path, exc) from exc
        self._pos.close()
        self._pos = LineFile(path)

    def finish(self, summary: dict) -> None:
        """Write summary.json (a temporary file, then renamed) and release the lock."""
        self.close(release=False)
        path = self.path / "summary.json"
        tmp = self.path / "summary.json.tmp"
        try:
            out = LineFile(tmp)
            try:
                out.cut(0)
                out.write(json.dumps(strict_json(summary), indent=2, sort_keys=True,
                                     allow_nan=False) + "\n")
            finally:
                out.close()
            tmp.replace(path)
        except (OSError, RunWriteError) as exc:
            _remove(tmp)
            cause = exc.__cause__ if isinstance(exc, RunWriteError) else exc
            raise write_error(path, cause) from exc
        finally:
            self.lock.release()

    def close(self, release: bool = True) -> None:
        for f in (self._steps, self._csv, self._pos):
            f.close()
        if release:
            self.lock.release()


def _remove(path: Path) -> None:
    try:
        path.unlink()
    except OSError:
        pass
