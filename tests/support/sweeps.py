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


TIMINGS = ("step_wall_ms",)  # the columns and summary keys that are wall-clock times


def _drop_timings(path: Path, prefixes: tuple[str, ...] = ()) -> list[list[str]]:
    import csv

    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    keep = [n for n, c in enumerate(rows[0]) if c not in TIMINGS and not c.startswith(prefixes)]
    return [[r[n] for n in keep] for r in rows]


def assert_same_tables(a: Path, b: Path, table: str, ignore: tuple[str, ...] = ()) -> None:
    """The case tables of sweeps ``a`` and ``b`` are the same bytes once each ``run_dir`` cell
    names its own folder; their step tables the same cells, wall-clock times and the columns
    starting with one of ``ignore`` aside."""
    text_a = (a / table).read_text().replace(str(a), "SWEEP")
    text_b = (b / table).read_text().replace(str(b), "SWEEP")
    assert text_a == text_b
    assert _drop_timings(a / "sweep_steps.csv", ignore) == _drop_timings(b / "sweep_steps.csv",
                                                                          ignore)


def assert_same_run_dirs(a: Path, b: Path, cases: list[str]) -> None:
    """Each case's run directory holds the same files, the same bytes but for wall-clock
    times (``step_wall_ms``, ``wall_time_s``)."""
    import json

    for case in cases:
        ra, rb = a / case, b / case
        files_a = sorted(p.relative_to(ra) for p in ra.rglob("*") if p.name != ".lock")
        assert files_a == sorted(p.relative_to(rb) for p in rb.rglob("*") if p.name != ".lock")
        for name in ("positions.csv", "steps.jsonl", "scenario.toml"):
            assert (ra / name).read_bytes() == (rb / name).read_bytes(), (case, name)
        assert _drop_timings(ra / "metrics.csv") == _drop_timings(rb / "metrics.csv"), case
        sa, sb = (json.loads((r / "summary.json").read_text()) for r in (ra, rb))
        for s in (sa, sb):
            s.pop("wall_time_s")
            s["final"].pop("step_wall_ms", None)
        assert sa == sb, case


def ledger_lines(out: Path) -> list[dict]:
    """The finished cases of a sweep's ledger (a line cut short is not one)."""
    import json

    path = out / "sweep_ledger.jsonl"
    if not path.exists():
        return []
    out_lines = []
    for line in path.read_text().splitlines()[1:]:
        try:
            out_lines.append(json.loads(line))
        except json.JSONDecodeError:
            pass
    return out_lines
