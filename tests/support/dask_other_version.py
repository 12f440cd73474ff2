"""A worker preload for the Dask sweep tests: the worker says it runs another covtrack."""

from __future__ import annotations


def dask_setup(worker) -> None:
    from covtrack.supervisor.study import sweep_dask

    sweep_dask.identity = lambda: {"version": "0.0.1", "sources": "0" * 64}
