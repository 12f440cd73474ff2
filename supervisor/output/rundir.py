"""The run directory, the output contract other tools read (docs/outputs.md documents it).

``runs/<run_id>/``: ``scenario.toml`` (every default filled in), ``steps.jsonl`` (one record per
completed step, appended and flushed), ``metrics.csv`` (one row per step), ``summary.json``,
``recording.rrd`` and ``plots/*.png``.  Files are append-only while a run goes on, so a crashed
supervisor loses no completed step.
"""

from __future__ import annotations

import csv
import json
import math
import os
import secrets
import time
from pathlib import Path

from covtrack.common.metrics import REGISTRY
from covtrack.common.protocol.messages import PROTOCOL_TYPES
from covtrack.common.scenario import schema as scn

MESSAGE_KINDS = tuple(t.KIND for t in PROTOCOL_TYPES)
COLUMNS = ("step", *REGISTRY, "boundary_agents", "rects_sent", "rects_received",
           "rects_to_non_boundary",
           *(f"msgs_{k}" for k in MESSAGE_KINDS), "msgs_acks", "msgs_retransmitted",
           "msgs_lost", "msgs_stale", "msgs_rejected", "step_wall_ms")


def new_run_id(name: str) -> str:
    return f"{name}-{time.strftime('%Y%m%d-%H%M%S')}-{secrets.token_hex(2)}"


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


class RunDir:
    """Writer of one run directory."""

    def __init__(self, path: Path, sc: scn.Scenario | None = None, *, resume: bool = False):
        self.path = Path(path)
        if not resume and (self.path / "steps.jsonl").exists():
            raise scn.ScenarioError(f"{self.path}: a run directory already exists there "
                                    "(pick another --run-id, or `covtrack resume` it)")
        self.path.mkdir(parents=True, exist_ok=True)
        (self.path / "plots").mkdir(exist_ok=True)
        if sc is not None and not resume:
            (self.path / "scenario.toml").write_text(scn.dumps(sc))
        new_csv = not (self.path / "metrics.csv").exists()
        self._steps = open(self.path / "steps.jsonl", "a", encoding="utf-8")  # noqa: SIM115
        self._csv_file = open(self.path / "metrics.csv", "a", newline="")  # noqa: SIM115
        self._csv = csv.DictWriter(self._csv_file, fieldnames=COLUMNS, restval=0)
        if new_csv:
            self._csv.writeheader()

    def append(self, record: dict, row: dict) -> None:
        """Write one completed step and flush it to disk: the metrics row first, then the
        record, so ``steps.jsonl`` is the commit point — after a crash metrics.csv holds every
        recorded step (maybe one more, which ``covtrack resume`` cuts)."""
        self._csv.writerow({k: _cell(row.get(k, 0)) for k in COLUMNS})
        self._csv_file.flush()
        os.fsync(self._csv_file.fileno())
        self._steps.write(json.dumps(record, separators=(",", ":")) + "\n")
        self._steps.flush()
        os.fsync(self._steps.fileno())

    def finish(self, summary: dict) -> None:
        self.close()
        tmp = self.path / "summary.json.tmp"
        tmp.write_text(json.dumps(summary, indent=2, sort_keys=True) + "\n")
        tmp.replace(self.path / "summary.json")

    def close(self) -> None:
        for f in (self._steps, self._csv_file):
            if not f.closed:
                f.close()


def _cell(v):
    if isinstance(v, float) and not math.isfinite(v):
        return "nan"
    return v


def read_steps(path: Path) -> list[dict]:
    """The complete records of steps.jsonl (a torn last line from a crash is left out); a line
    that is not a JSON record is a ``ScenarioError`` naming the file and the line."""
    out = []
    name = Path(path) / "steps.jsonl"
    with open(name, "rb") as f:
        for n, line in enumerate(f, 1):
            if not line.endswith(b"\n"):
                break
            out.append(_record(line, name, n))
    return out


def _record(line: bytes, name: Path, n: int) -> dict:
    try:
        rec = json.loads(line.decode("utf-8"))
    except UnicodeDecodeError:
        raise scn.ScenarioError(f"{name}: line {n}: not UTF-8 text") from None
    except ValueError as exc:
        raise scn.ScenarioError(f"{name}: line {n}: not a JSON record ({exc.msg})") from None
    if not isinstance(rec, dict) or not isinstance(rec.get("step"), int):
        raise scn.ScenarioError(f"{name}: line {n}: not a step record (no integer 'step')")
    return rec


def read_metrics(path: Path) -> list[dict]:
    """The rows of metrics.csv as numbers; a cell that is not one is a ``ScenarioError`` naming
    the file and the line."""
    name = Path(path) / "metrics.csv"
    rows = []
    try:
        with open(name, newline="", encoding="utf-8") as f:
            for n, row in enumerate(csv.DictReader(f), 2):
                try:
                    rows.append({k: float(v) for k, v in row.items()})
                except (TypeError, ValueError):
                    raise scn.ScenarioError(f"{name}: line {n}: not a row of numbers") from None
    except UnicodeDecodeError:
        raise scn.ScenarioError(f"{name}: not UTF-8 text") from None
    return rows
