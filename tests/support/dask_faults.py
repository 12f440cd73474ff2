"""A worker preload for the Dask sweep tests (``dask worker --preload THIS_FILE``): a case whose
sensing radius is ``RAISE_AT`` raises in every attempt, one at ``CRASH_AT`` kills its worker
process (``os._exit``) in every attempt; every other case runs as usual."""

from __future__ import annotations

import os

RAISE_AT, CRASH_AT = 3.125, 3.375


def dask_setup(worker) -> None:
    from covtrack.supervisor.run import central

    real = central.run_centralized

    def run_centralized(sc, out, **kwargs):
        if sc.agents.sensing_radius_m == RAISE_AT:
            raise RuntimeError(f"a case that always fails (sensing radius {RAISE_AT})")
        if sc.agents.sensing_radius_m == CRASH_AT:
            os._exit(3)
        return real(sc, out, **kwargs)

    central.run_centralized = run_centralized
