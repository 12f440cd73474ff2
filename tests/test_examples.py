"""Every script in examples/ runs from a clean directory and exits 0."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = sorted((Path(__file__).resolve().parents[1] / "examples").glob("*.py"))


def test_there_are_examples():
    names = {p.name for p in EXAMPLES}
    assert names >= {"run_and_read.py", "fault_study.py", "sweep_replicates.py"}


@pytest.mark.integration
@pytest.mark.parametrize("script", EXAMPLES, ids=lambda p: p.name)
def test_example_runs(script, tmp_path):
    res = subprocess.run([sys.executable, str(script), str(tmp_path / "runs")], cwd=tmp_path,
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-3000:]
    assert res.stdout.strip(), "an example says what it found"
    assert any((tmp_path / "runs").iterdir())


def test_the_examples_use_only_the_public_api():
    """An example imports ``covtrack`` itself, never one of its modules (``covtrack.api`` and
    ``covtrack.supervisor...`` are internals), and nothing else outside the standard library."""
    import ast

    for script in EXAMPLES:
        tree = ast.parse(script.read_text())
        names = {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
        names |= {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
        assert {n for n in names if n.split(".")[0] not in sys.stdlib_module_names} \
            == {"covtrack"}, script.name
