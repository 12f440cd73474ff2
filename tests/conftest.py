"""Runs made by the tests draw no plots (``COVTRACK_PLOTS=off``, ``supervisor.output.extras``)
but in the tests marked ``plots`` and the fixtures that set it ``on``, which look at them:
~3 s of matplotlib per run, and the default test run makes over a hundred runs whose figures
nobody looks at.  The figure functions and ``covtrack plot`` are tested where they are called
(tests/test_plots.py, tests/test_sweep_figures.py)."""

from __future__ import annotations

import os

import pytest


def pytest_configure(config) -> None:
    os.environ["COVTRACK_PLOTS"] = "off"  # the processes the tests start inherit it


@pytest.fixture(autouse=True)
def _plots_where_looked_at(request, monkeypatch):
    if request.node.get_closest_marker("plots") is not None:
        monkeypatch.setenv("COVTRACK_PLOTS", "on")
