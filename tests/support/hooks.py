"""Hooks into a distributed run's supervisor, for tests and benchmarks."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterator
from contextlib import contextmanager

from covtrack.supervisor.run import launch


@contextmanager
def during_steps(fn: Callable[[int, launch.Launch], None]) -> Iterator[None]:
    """Within the block, every local distributed run calls ``fn(k, its Launch)`` as its
    ``StepStart(k)`` is out, before the launcher's own ``during_step`` (its scheduled kills)."""
    real = launch.Launch.hooks

    def hooks(self: launch.Launch):
        h = real(self)

        def during(k: int) -> None:
            fn(k, self)
            h.during_step(k)

        return dataclasses.replace(h, during_step=during)

    launch.Launch.hooks = hooks
    try:
        yield
    finally:
        launch.Launch.hooks = real
