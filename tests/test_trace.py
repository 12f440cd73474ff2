"""runtime.trace: off by default; on, each process writes its sends and deliveries."""

from __future__ import annotations

from covtrack.runtime import trace


def test_off_without_the_variable(monkeypatch):
    monkeypatch.setattr(trace, "DIR", None)
    assert trace.tracer(("agent", 3)) is None


def test_rows_are_written_in_order_and_flushed_once(tmp_path, monkeypatch):
    monkeypatch.setattr(trace, "DIR", str(tmp_path))
    t = trace.tracer(("agent", 3))
    t.add("S", 2000, "AgentPos", ("agent", 4))
    t.add("R", 2000, "Ghs", ("agent", 5))
    t.flush()
    t.flush()  # nothing new: nothing appended
    (path,) = tmp_path.glob("agent-3-*.tsv")
    rows = [line.split("\t") for line in path.read_text().splitlines()]
    assert [r[1:] for r in rows] == [["S", "2000", "AgentPos", "agent", "4"],
                                     ["R", "2000", "Ghs", "agent", "5"]]
    assert int(rows[0][0]) <= int(rows[1][0])
