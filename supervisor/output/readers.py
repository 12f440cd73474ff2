"""Readers of a run directory's files: ``steps.jsonl``, ``metrics.csv``, ``positions.csv``, and
the ``params`` block of ``summary.json`` (``run_params``).

A reader needs no lock (``rundir``): files are appended to one whole line at a time, and a torn
last line of ``steps.jsonl`` (a crash while writing) is left out.  Every bad line is one
``ScenarioError`` naming the file and the line.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

from covtrack.common.scenario import schema as scn
from covtrack.supervisor.output.tidy import parse_cell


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
    """The rows of metrics.csv, typed as written (int, bool, float; ``tidy.parse_cell``), an
    empty cell (an undefined value) as nan; a cell that is not a number is a ``ScenarioError``
    naming the file and the line."""
    name = Path(path) / "metrics.csv"
    rows = []
    try:
        with open(name, newline="", encoding="utf-8") as f:
            for n, row in enumerate(csv.DictReader(f), 2):
                try:
                    rows.append({k: _number(v) for k, v in row.items()})
                except (TypeError, ValueError):
                    raise scn.ScenarioError(f"{name}: line {n}: not a row of numbers") from None
    except UnicodeDecodeError:
        raise scn.ScenarioError(f"{name}: not UTF-8 text") from None
    return rows


def _number(text: str):
    v = parse_cell(text)
    return math.nan if v is None else v


def read_positions(path: Path) -> list[dict]:
    """The rows of RUN_DIR/positions.csv, typed (None where a cell is empty); a cell that does
    not parse is a ``ScenarioError`` naming the file and the line."""
    name = Path(path) / "positions.csv"
    rows = []
    with open(name, newline="", encoding="utf-8") as f:
        for n, row in enumerate(csv.DictReader(f), 2):
            try:
                rows.append({k: v if k == "kind" else parse_cell(v) for k, v in row.items()})
            except (TypeError, ValueError):
                raise scn.ScenarioError(f"{name}: line {n}: not a positions row") from None
    return rows


def run_params(path: Path) -> dict:
    """summary.json's ``params`` block, else (a run stopped before summary.json was written)
    the same block derived from scenario.toml (``rundir.summary_params``, as the recorder
    derives it); ``ScenarioError`` if there is neither."""
    run_dir = Path(path)
    try:
        return json.loads((run_dir / "summary.json").read_text(encoding="utf-8"))["params"]
    except (OSError, ValueError, KeyError, TypeError):
        pass
    from covtrack.common.control.lloyd import Params
    from covtrack.supervisor.output.rundir import summary_params

    if not (run_dir / "scenario.toml").is_file():
        raise scn.ScenarioError(f"{run_dir}: not a run directory (no summary.json, no "
                                "scenario.toml)")
    sc = scn.load(run_dir / "scenario.toml")
    return summary_params(sc, Params.from_scenario(sc))
