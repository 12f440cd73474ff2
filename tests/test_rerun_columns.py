"""Steps sent to Rerun in columns (`rerun_columns.ColumnBuffer`) give the recording that one
`rr.log` per row gives: the same values of every entity, component and step, read back from the
.rrd files; and the buffer flushes when it says it does."""

from __future__ import annotations

import numpy as np
import pytest
import rerun as rr
from rerun.chunk import RrdReader

from covtrack.supervisor.output.rerun_columns import ColumnBuffer, batches_of, log_rows
from covtrack.supervisor.output.rerun_layout import POSITIONS, cell_strip, scalar, vec2s
from covtrack.supervisor.output.rerun_sink import RerunSink
from tests.test_rerun_sink import PARAMS, metrics_row, synthetic_run


class PerRow(RerunSink):
    """The reference: every row logged with its own `rr.log` at its step."""

    def _at(self, path: str, *items) -> None:
        log_rows(self._rec, path, [(self._step, batches_of(items))])


def contents(path) -> dict:
    """(entity, static, column, step) -> the values logged, from every chunk of the file."""
    out: dict = {}
    for static in (False, True):
        for chunk in RrdReader(path).stream().filter(is_static=static).to_chunks():
            batch = chunk.to_record_batch()
            names = batch.schema.names
            steps = batch.column("step").to_pylist() if "step" in names else [None] * len(batch)
            for name in (n for n in names if ":" in n and "RecordingInfo" not in n):
                for step, value in zip(steps, batch.column(name).to_pylist(), strict=True):
                    if value is not None:
                        out.setdefault((chunk.entity_path, static, name, step), []).append(value)
    return out


def comings_and_goings(n_steps: int) -> list[dict]:
    """The synthetic run with an agent and a target away for a while, and no rect at one step."""
    records = synthetic_run(n_steps=n_steps, n_agents=5, n_targets=4)
    for k in range(3, 7):
        records[k]["agents"] = [a for a in records[k]["agents"] if a["id"] != 2]
        records[k]["mst_edges"] = [[0, 1], [1, 3], [3, 4]]
        records[k]["targets"] = [t for t in records[k]["targets"] if t["id"] != 1]
    records[5]["rect"] = None
    records[8]["agents"][0]["cell"] = None  # a cell with no outline: no strip
    return records


@pytest.mark.parametrize("flush_s, n_steps", [(None, 12), (0.0, 12), (None, 70)],
                         ids=["file", "every step", "file, a batch of 64 steps and one of 6"])
def test_a_sink_in_columns_writes_what_rr_log_per_row_writes(tmp_path, flush_s, n_steps):
    records = comings_and_goings(n_steps)
    for name, kind in (("columns.rrd", RerunSink), ("rows.rrd", PerRow)):
        with kind(PARAMS, path=tmp_path / name, flush_s=flush_s) as sink:
            for rec in records:
                sink.log_step(rec, metrics_row(rec["step"]))
                if rec["step"] == 4:
                    sink.log_event(4, "WARN", "agent:2 lost")
    columns, rows = contents(tmp_path / "columns.rrd"), contents(tmp_path / "rows.rrd")
    assert columns.keys() == rows.keys()
    assert [k for k in columns if columns[k] != rows[k]] == []
    steps = {k[3] for k in columns if k[0] == "/world/agents/2" and not k[1]}
    assert steps == set(range(n_steps)) - {4, 5, 6}  # emptied at step 3, back at step 7


def test_the_buffer_splits_an_entity_where_its_components_change(tmp_path):
    rec = rr.RecordingStream("covtrack-test")
    rec.save(tmp_path / "columns.rrd")
    ref = rr.RecordingStream("covtrack-test")
    ref.save(tmp_path / "rows.rrd")
    buf = ColumnBuffer(max_wait_s=1e9, max_steps=1000)
    rows = []
    for k in range(9):
        here = vec2s(np.full(2, float(k)), POSITIONS) + [cell_strip(
            [[k, 0], [k + 1, 0], [k, 1]] if k % 4 else None)]
        if k in (4, 5):  # a step that logs something else on the same entity
            here = [scalar(float(k))]
        rows.append((k, here))
        buf.put("a", k, [here])
    buf.flush(rec)
    log_rows(ref, "a", rows)
    for stream in (rec, ref):
        stream.flush()
        stream.disconnect()
    assert contents(tmp_path / "columns.rrd") == contents(tmp_path / "rows.rrd")
    assert len(contents(tmp_path / "rows.rrd")) == 7 + 7 + 2  # positions, strips, scalars


def test_the_buffer_is_due_after_its_steps_or_its_wait():
    now = [0.0]
    buf = ColumnBuffer(max_wait_s=2.0, max_steps=3, clock=lambda: now[0])
    assert not buf.due()
    buf.put("a", 0, [scalar(1.0)])
    buf.put("b", 0, [scalar(1.0)])
    buf.put("a", 1, [scalar(2.0)])
    assert not buf.due()  # two steps, 0 s
    buf.put("a", 2, [scalar(3.0)])
    assert buf.due()  # three steps
    buf = ColumnBuffer(max_wait_s=2.0, max_steps=3, clock=lambda: now[0])
    buf.put("a", 7, [scalar(1.0)])
    now[0] = 1.9
    assert not buf.due()
    now[0] = 2.0
    assert buf.due()  # 2 s since the buffer was made
    buf.flush(rr.RecordingStream("covtrack-test"))
    assert not buf.due()  # nothing buffered
    now[0] = 5.0
    buf.put("a", 8, [scalar(1.0)])
    assert buf.due()  # the first step 2 s or more after the last flush goes at once
    buf.flush(rr.RecordingStream("covtrack-test"))
    now[0] = 6.0
    buf.put("a", 9, [scalar(1.0)])
    assert not buf.due()  # 1 s after the last flush


class Failing:
    """A recording stream whose second `log` raises (rows below ``MIN_COLUMN`` are logged)."""

    def __init__(self):
        self.calls = 0

    def set_time(self, *args, **kwargs) -> None:
        pass

    def log(self, *args, **kwargs) -> None:
        self.calls += 1
        if self.calls == 2:
            raise OSError("disk full")


def test_a_flush_that_raises_keeps_the_rows_it_did_not_send():
    buf = ColumnBuffer(max_wait_s=1e9)
    for path in ("a", "b", "c"):
        buf.put(path, 0, [scalar(1.0)])
    with pytest.raises(OSError):
        buf.flush(Failing())
    assert list(buf._rows) == ["b", "c"]  # "a" was sent; "b" raised and is kept
    sent = Failing()
    sent.calls = 2
    buf.flush(sent)
    assert sent.calls == 4 and buf._rows == {}
