"""Steps logged to Rerun in columns: what `RerunSink` logs per step, sent a few steps at a time.

`rr.log` costs ~50-100 µs per call whatever it carries, and a base step makes ~60 of them (two
per agent, one per target and per metric, the aggregates): ~4 ms of the supervisor's CPU per
step, on a machine whose cores the robots keep busy.  `ColumnBuffer` keeps each entity's
component batches (as plain numbers, ``Lazy``) per step instead and sends them with one
`rr.send_columns` per entity and run of steps: the same rows (entity, `step`, components) in
the recording, for a fraction of the CPU (benchmarks/bench_rerun.py).  One `send_columns`
costs about three `rr.log` calls, so an entity with fewer than ``MIN_COLUMN`` rows to send is
logged row by row instead.

A flush happens (checked after each step) once ``max_steps`` steps are buffered or the last
flush is ``max_wait_s`` old, and at `close`: in a file the rows are the same, only later; a live
viewer sees a step at once if steps come more than ``max_wait_s`` apart, else up to
``max_wait_s`` late.  An entity's rows go out in step order, split where the set of components
logged changes (a row may log fewer components than the one before: an agent whose cell has
no outline logs no strip), so each column has a value at every row it covers.  Each entity's
rows leave the buffer once sent, so an exception in the middle of a flush loses none of the
others: `close` sends them.

Rows sent in columns carry only the ``step`` timeline: `send_columns` does not add Rerun's own
``log_time`` and ``log_tick``, which `rr.log` does (a run of fewer than ``MIN_COLUMN`` rows,
logged row by row, gets the time it was sent).  The recording's timeline is ``step``.
"""

from __future__ import annotations

import time

import numpy as np
import pyarrow as pa
import rerun as rr

VEC2 = rr.components.Position2DBatch._ARROW_DATATYPE  # also HalfSize2D's
STRIP = rr.components.LineStrip2DBatch._ARROW_DATATYPE
MIN_COLUMN = 3  # rows of one entity worth one send_columns (else one rr.log per row)


class ColumnBuffer:
    """Per entity, the component batches of the steps not yet sent."""

    def __init__(self, max_wait_s: float, max_steps: int = 64, clock=time.monotonic):
        self.max_wait_s, self.max_steps, self.clock = max_wait_s, max_steps, clock
        self._rows: dict[str, list[tuple[int, list]]] = {}
        self._steps: set[int] = set()
        self._last = clock()  # when the buffer was last flushed (or made)

    def put(self, path: str, step: int, items) -> None:
        """Log ``items`` to ``path`` at ``step`` (``batches_of``)."""
        self._rows.setdefault(path, []).append((step, batches_of(items)))
        self._steps.add(step)

    def due(self) -> bool:
        return bool(self._rows) and (
            len(self._steps) >= self.max_steps or self.clock() - self._last >= self.max_wait_s)

    def flush(self, rec: rr.RecordingStream) -> None:
        """Send every buffered row to ``rec``, one `send_columns` per entity and run of rows
        with the same components."""
        self._steps, self._last = set(), self.clock()
        while self._rows:
            path = next(iter(self._rows))
            entries = self._rows[path]
            for run in _runs(list(entries)):
                if len(run) >= MIN_COLUMN:
                    _send(rec, path, run)
                else:
                    log_rows(rec, path, run)
                del entries[:len(run)]  # sent: not again if a later run raises
            del self._rows[path]


def batches_of(items) -> list:
    """Archetypes, component batches (anything with ``component_descriptor()`` and
    ``as_arrow_array()``) or lists of them, as `rr.log` takes them: their component batches."""
    batches: list = []
    for item in items:
        if isinstance(item, list):
            batches += item
        elif hasattr(item, "as_component_batches"):
            batches += item.as_component_batches()
        else:
            batches.append(item)
    return batches


def log_rows(rec: rr.RecordingStream, path: str, rows: list[tuple[int, list]]) -> None:
    """One `rr.log` per (step, batches) row, at its step."""
    for step, batches in rows:
        rec.set_time("step", sequence=step)
        rec.log(path, [rr.DescribedComponentBatch(Ready(b.as_arrow_array()),
                                                  b.component_descriptor()) for b in batches])


def _signature(batches: list) -> tuple:
    return tuple(str(b.component_descriptor()) for b in batches)


def _runs(entries: list[tuple[int, list]]) -> list[list[tuple[int, list]]]:
    """Consecutive entries with the same components, in the order logged."""
    out: list[list[tuple[int, list]]] = []
    last = None
    for entry in entries:
        sig = _signature(entry[1])
        if sig != last:
            out.append([])
            last = sig
        out[-1].append(entry)
    return out


def _send(rec: rr.RecordingStream, path: str, run: list[tuple[int, list]]) -> None:
    steps = [step for step, _ in run]
    columns = []
    for n, first in enumerate(run[0][1]):
        items = [batches[n] for _, batches in run]
        kind = type(first)
        if isinstance(first, Lazy) and all(type(it) is kind for it in items):
            array, lengths = kind.concat(items)
        else:
            arrays = [it.as_arrow_array() for it in items]
            array, lengths = pa.concat_arrays(arrays), [len(a) for a in arrays]
        column = rr.ComponentColumn(first.component_descriptor(), Ready(array))
        columns.append(column.partition(lengths))
    rr.send_columns(path, indexes=[rr.TimeColumn("step", sequence=steps)], columns=columns,
                    recording=rec)


class Ready:
    """A ready Arrow array, as a component batch (`as_arrow_array` only)."""

    __slots__ = ("array",)

    def __init__(self, array: pa.Array):
        self.array = array

    def as_arrow_array(self) -> pa.Array:
        return self.array


class Lazy:
    """A component batch kept as numbers until it is sent: `as_arrow_array` for `rr.log`,
    ``concat`` for the steps of one column (one Arrow array for all, and their lengths)."""

    __slots__ = ("data", "descriptor")

    def __init__(self, data, descriptor: rr.ComponentDescriptor):
        self.data, self.descriptor = data, descriptor

    def component_descriptor(self) -> rr.ComponentDescriptor:
        return self.descriptor

    def as_arrow_array(self) -> pa.Array:
        return self.concat([self])[0]

    @staticmethod
    def concat(items: list) -> tuple[pa.Array, list[int]]:
        raise NotImplementedError


class Vec2s(Lazy):
    """Vec2D components (positions, centers, half sizes): ``data`` a flat float32 array."""

    @staticmethod
    def concat(items: list) -> tuple[pa.Array, list[int]]:
        flat = np.concatenate([it.data for it in items]) if len(items) > 1 else items[0].data
        return (pa.FixedSizeListArray.from_arrays(flat, type=VEC2),
                [len(it.data) // 2 for it in items])


class Scalar(Lazy):
    """One ``Scalars`` value: ``data`` a float."""

    @staticmethod
    def concat(items: list) -> tuple[pa.Array, list[int]]:
        return pa.array([it.data for it in items], type=pa.float64()), [1] * len(items)


class Strip(Lazy):
    """At most one line strip: ``data`` its vertices, a float32 array of shape (n, 2); no
    strip when n = 0."""

    @staticmethod
    def concat(items: list) -> tuple[pa.Array, list[int]]:
        rings = [it.data for it in items if len(it.data)]
        ends = np.cumsum([0, *(len(r) for r in rings)], dtype=np.int32)
        flat = np.concatenate(rings).reshape(-1) if rings else np.zeros(0, np.float32)
        points = pa.FixedSizeListArray.from_arrays(flat, type=VEC2)
        return (pa.ListArray.from_arrays(pa.array(ends), points, type=STRIP),
                [1 if len(it.data) else 0 for it in items])
