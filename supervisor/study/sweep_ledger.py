"""A sweep's ledger, ``SWEEP_DIR/sweep_ledger.jsonl``: what makes ``covtrack sweep --resume``.

The first line is the header: the sweep as it was asked for (sweep file, steps, ``--set``
items, seeds, the ``[limit]`` grid on or off, centralised or distributed) and every case it
holds, each with the SHA-256 of its scenario text (``scenario.toml``).  Then one line per
finished case, appended and flushed to disk once the case's run directory is whole: its
outcome, error, attempts, executor and worker.  A case has a line, or it has not finished.

``--resume`` reads the ledger, loads the sweep file again with the header's settings, checks
that it gives the same cases with the same scenarios, keeps every case with a line (completed
or failed: none runs twice) and runs the others after removing what an interrupted attempt
left of their run directories.  A last line cut short (the client killed while writing it) is
no line.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from dataclasses import dataclass
from pathlib import Path

from covtrack.common.scenario.schema import ScenarioError, dumps
from covtrack.supervisor.study.sweep_cases import Case
from covtrack.supervisor.study.sweep_spec import Sweep

LEDGER = "sweep_ledger.jsonl"
FORMAT = 1


def digest(case: Case) -> str:
    """The SHA-256 of the case's scenario text (every default filled in)."""
    return hashlib.sha256(dumps(case.scenario).encode()).hexdigest()


def header(sw: Sweep, cases: list[Case], *, distributed: bool, limit: bool) -> dict:
    return {"ledger": FORMAT, "sweep": sw.name, "source": str(Path(sw.source).resolve()),
            "steps": sw.steps, "sets": list(sw.cli_sets),
            "seeds": list(sw.seeds) if sw.seeds else None, "limit": limit,
            "mode": "distributed" if distributed else "centralized",
            "cases": [{"case": c.slug, "scenario_sha256": digest(c)} for c in cases]}


@dataclass
class Ledger:
    """The ledger file of ``out``: its header and the line of each finished case (by slug)."""

    path: Path
    head: dict
    done: dict[str, dict]

    @classmethod
    def create(cls, out: Path, head: dict) -> Ledger:
        path = Path(out) / LEDGER
        with open(path, "w", encoding="utf-8") as f:
            f.write(json.dumps(head) + "\n")
            f.flush()
            os.fsync(f.fileno())
        return cls(path, head, {})

    @classmethod
    def read(cls, out: Path) -> Ledger:
        """The ledger of the sweep folder ``out`` (ScenarioError naming the file if none)."""
        path = Path(out) / LEDGER
        try:
            data = path.read_bytes()
        except FileNotFoundError:
            raise ScenarioError(f"{path}: no such file: {out} is not a sweep that "
                                "covtrack sweep can resume") from None
        if data and not data.endswith(b"\n"):  # a last line cut short: cut it off
            data = data[:data.rfind(b"\n") + 1]
            os.truncate(path, len(data))
        lines = data.decode("utf-8", errors="replace").splitlines()
        try:
            head = json.loads(lines[0]) if lines else None
        except json.JSONDecodeError:
            head = None
        if not isinstance(head, dict) or head.get("ledger") != FORMAT:
            raise ScenarioError(f"{path}: line 1: not a sweep ledger header")
        done = {}
        for line in lines[1:]:
            try:
                entry = json.loads(line)
            except json.JSONDecodeError:
                continue  # a line cut short by a kill: that case had not finished
            done[entry["case"]] = entry
        return cls(path, head, done)

    def record(self, entry: dict) -> None:
        """Append one finished case's line, on disk before this returns."""
        if entry["case"] in self.done:
            raise RuntimeError(f"{self.path}: case {entry['case']} finished twice")
        with open(self.path, "a", encoding="utf-8") as f:
            f.write(json.dumps(entry) + "\n")
            f.flush()
            os.fsync(f.fileno())
        self.done[entry["case"]] = entry


def check_same(ledger: Ledger, head: dict) -> None:
    """The sweep file, loaded again, gives the cases the ledger holds (ScenarioError if not)."""
    old, new = ledger.head, head
    for key in ("sweep", "mode", "steps", "sets", "seeds", "limit"):
        if old.get(key) != new.get(key):
            raise ScenarioError(f"{ledger.path}: {key}: the sweep was started with "
                                f"{old.get(key)!r}, resuming would give {new.get(key)!r}")
    was = {c["case"]: c["scenario_sha256"] for c in old["cases"]}
    now = {c["case"]: c["scenario_sha256"] for c in new["cases"]}
    if set(was) != set(now):
        extra = sorted(set(was) ^ set(now))[0]
        raise ScenarioError(f"{ledger.path}: case {extra}: the sweep file {old['source']} no "
                            "longer gives the cases the sweep was started with")
    for case, sha in was.items():
        if now[case] != sha:
            raise ScenarioError(f"{ledger.path}: case {case}: its scenario changed since the "
                                f"sweep started (the sweep file {old['source']} or its base)")


def clear_unfinished(out: Path, slugs: list[str]) -> None:
    """Remove what interrupted attempts left of these cases' run directories.  A directory
    whose lock another process still holds (a worker of the interrupted sweep, still running
    the case) is refused: ``RunDirBusy`` names that process."""
    from covtrack.supervisor.output.rundir import RunLock

    for slug in slugs:
        run_dir = Path(out) / slug
        if not run_dir.exists():
            continue
        if (run_dir / ".lock").exists():
            RunLock(run_dir).release()  # raises RunDirBusy if its writer is still at work
        shutil.rmtree(run_dir)
