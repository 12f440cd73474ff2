"""Helpers of the tests that start router, robots and supervisor as separate processes
(`tests/test_netns.py`, `tests/test_supervisor_signal.py`, `tests/test_docker.py`): the base
scenario with another step count written to a file, and how many steps a run directory holds
so far."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from covtrack.common.scenario.schema import dumps, load

ROOT = Path(__file__).resolve().parents[2]


def base_scenario(folder: Path, steps: int):
    """The base scenario with ``steps`` steps, and the file ``folder/base.toml`` it was
    written to."""
    sc = load(ROOT / "scenarios/base.toml")
    sc = dataclasses.replace(sc, run=dataclasses.replace(sc.run, steps=steps))
    path = folder / "base.toml"
    path.write_text(dumps(sc))
    return sc, path


def steps_written(path: Path) -> int:
    """The records in ``steps.jsonl`` at ``path`` (0 before the file exists)."""
    try:
        return path.read_text().count("\n")
    except FileNotFoundError:
        return 0
