"""A worker preload for the Dask sweep tests: the worker says it runs another covtrack."""

from __future__ import annotations


def dask_setup(worker) -> None:
    from covtrack.supervisor.study import sweep_dask

    real = sweep_dask.identity()
    sweep_dask.identity = lambda: {**real, "version": "0.0.1", "sources": "0" * 64}
