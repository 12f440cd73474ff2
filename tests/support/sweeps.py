"""Helpers of the sweep tests: write a sweep file, check that a bad one is refused clearly."""

from __future__ import annotations

from pathlib import Path

import pytest

from covtrack.common.scenario.schema import ScenarioError
from covtrack.supervisor.study import sweep


def write_sweep(tmp_path: Path, text: str, name: str = "s.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def assert_refused(tmp_path: Path, text: str, message: str) -> None:
    """``load_sweep`` refuses the file in ONE line naming the file and holding ``message``."""
    path = write_sweep(tmp_path, text)
    with pytest.raises(ScenarioError) as err:
        sweep.load_sweep(path)
    assert message in str(err.value) and str(path) in str(err.value)
    assert "\n" not in str(err.value)
