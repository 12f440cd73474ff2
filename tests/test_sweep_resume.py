"""The sweep's ledger and ``--resume`` (finished cases kept, none run twice, none missing), a
failing case kept apart from the others, and the table as data (types, Parquet, DataFrame), on
the local executor in this process."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from covtrack.common.scenario.schema import ScenarioError
from covtrack.supervisor.run import central
from covtrack.supervisor.study import sweep, sweep_cli, sweep_table
from tests.support.sweeps import ledger_lines, write_sweep

ROOT = Path(__file__).resolve().parents[1]
BASE = ROOT / "scenarios" / "base.toml"
TEXT = f"""
[sweep]
name = "r"
base = "{BASE}"
steps = 5
metric = "sum_dist_to_center"

[vary]
key = "agents.sensing_radius_m"
values = [2.5, 3.0, 3.5]

[replicates]
seeds = [0, 1]
"""
SLUGS = ["00_2p5_seed0", "00_2p5_seed1", "01_3_seed0", "01_3_seed1", "02_3p5_seed0",
         "02_3p5_seed1"]


def _run(tmp: Path, **kwargs) -> tuple[dict, Path]:
    sw = sweep.load_sweep(write_sweep(tmp, TEXT))
    return sweep.run_sweep(sw, tmp / "out", workers=1, progress=False, **kwargs), tmp / "out/r"


def _fail_at(monkeypatch, radius: float, exc: BaseException) -> list[str]:
    """Make the case of that sensing radius raise ``exc``; the names of the runs started."""
    real, started = central.run_centralized, []

    def run(sc, out, **kwargs):
        started.append(sc.run.name)
        if sc.agents.sensing_radius_m == radius:
            raise exc
        return real(sc, out, **kwargs)

    monkeypatch.setattr(central, "run_centralized", run)
    return started


def test_the_ledger_has_the_sweep_and_every_finished_case_once(tmp_path):
    s, out = _run(tmp_path)
    lines = (out / "sweep_ledger.jsonl").read_text().splitlines()
    head = json.loads(lines[0])
    assert [c["case"] for c in head["cases"]] == SLUGS
    assert (head["steps"], head["seeds"], head["mode"], head["limit"]) == (5, [0, 1],
                                                                           "centralized", True)
    assert sorted(e["case"] for e in ledger_lines(out)) == SLUGS
    assert {(e["outcome"], e["attempts"], e["executor"]) for e in ledger_lines(out)} == {
        ("completed", 1, "local")}
    assert s["ledger"] == "sweep_ledger.jsonl" and s["failed"] == []
    assert s["executor"] == {"executor": "local", "workers": 1}


def test_resume_runs_what_a_killed_client_left_and_keeps_the_rest(tmp_path, monkeypatch):
    s, out = _run(tmp_path)
    table = (out / "r.csv").read_bytes()
    kept = {c: (out / c / "summary.json").read_bytes() for c in SLUGS[:2]}
    ledger = (out / "sweep_ledger.jsonl").read_text().splitlines()
    first_two = [ln for ln in ledger[1:] if json.loads(ln)["case"] in SLUGS[:2]]
    # as a client killed mid-sweep leaves it: two cases recorded, a line cut short, a run
    # directory half written, the rest not started
    (out / "sweep_ledger.jsonl").write_text("\n".join([ledger[0], *first_two]) + "\n"
                                           + ledger[3][:20])
    for c in SLUGS[3:]:
        import shutil

        shutil.rmtree(out / c)
    (out / SLUGS[3]).mkdir()
    (out / SLUGS[3] / "metrics.csv").write_text("step,cost_H\n0,")
    started = _fail_at(monkeypatch, -1.0, RuntimeError())
    s2 = sweep.resume_sweep(out, workers=1, progress=False)
    assert sorted(started) == sorted(f"r-{c}" for c in SLUGS[2:])  # none of the kept ones
    assert sorted(e["case"] for e in ledger_lines(out)) == SLUGS  # each once
    for c, summary in kept.items():
        assert (out / c / "summary.json").read_bytes() == summary
    assert (out / "r.csv").read_bytes() == table
    assert [c["outcome"] for c in s2["cases"]] == ["completed"] * 6


def test_an_interrupted_sweep_says_how_to_resume_and_resume_finishes_it(tmp_path,
                                                                       monkeypatch, capsys):
    _fail_at(monkeypatch, 3.0, KeyboardInterrupt())
    path = write_sweep(tmp_path, TEXT)
    assert sweep_cli.main([str(path), "--out", str(tmp_path / "out"), "--workers", "1",
                       "--no-progress"]) == 130
    out = tmp_path / "out" / "r"
    assert "interrupted; 2/6 cases finished" in capsys.readouterr().err
    assert [e["case"] for e in ledger_lines(out)] == SLUGS[:2]
    assert not (out / "sweep.json").exists()
    monkeypatch.undo()
    assert sweep_cli.main(["--resume", str(out), "--workers", "1", "--no-progress"]) == 0
    assert [e["case"] for e in ledger_lines(out)] == SLUGS
    meta = json.loads((out / "sweep.json").read_text())
    assert [c["outcome"] for c in meta["cases"]] == ["completed"] * 6


def test_resume_refuses_a_sweep_file_that_changed(tmp_path):
    _, out = _run(tmp_path)
    write_sweep(tmp_path, TEXT.replace("3.5]", "4.0]"))
    with pytest.raises(ScenarioError, match=r"sweep_ledger.jsonl: case 02_3p5_seed0: the sweep "
                                            "file .* no longer gives the cases"):
        sweep.resume_sweep(out, workers=1, progress=False)
    write_sweep(tmp_path, TEXT.replace("steps = 5", "steps = 5\nset = "
                                       '["agents.noise_std_m=0.1"]'))
    with pytest.raises(ScenarioError, match="case 00_2p5_seed0: its scenario changed"):
        sweep.resume_sweep(out, workers=1, progress=False)


@pytest.mark.parametrize(("argv", "message"), [
    (["--resume", "X", "--steps", "3"], "--steps: a resumed sweep keeps the settings"),
    (["s.toml", "--resume", "X"], "give a sweep file, or --resume SWEEP_DIR (not both)"),
    ([], "a sweep file is required"),
    (["--resume", "nope"], "nope/sweep_ledger.jsonl: no such file"),
])
def test_bad_resume_command_lines_are_one_line(tmp_path, capsys, monkeypatch, argv, message):
    monkeypatch.chdir(tmp_path)
    assert sweep_cli.main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]


def test_a_failing_case_is_named_and_the_others_complete(tmp_path, monkeypatch, capsys):
    _fail_at(monkeypatch, 3.0, RuntimeError("the sensor exploded"))
    path = write_sweep(tmp_path, TEXT)
    assert sweep_cli.main([str(path), "--out", str(tmp_path / "out"), "--workers", "1",
                       "--no-progress"]) == 1
    err = capsys.readouterr().err
    assert "case 01_3_seed0 (agents.sensing_radius_m = 3.0, seed 0) failed after 1 " \
           "attempt(s): the sensor exploded (RuntimeError)" in err
    meta = json.loads((tmp_path / "out" / "r" / "sweep.json").read_text())
    assert [f["case"] for f in meta["failed"]] == ["01_3_seed0", "01_3_seed1"]
    assert meta["failed"][1] == {"case": "01_3_seed1", "values": {"agents.sensing_radius_m": 3.0},
                                 "seed": 1, "outcome": "failed", "attempts": 1,
                                 "error": "the sensor exploded (RuntimeError)"}
    rows = sweep_table.read_rows(tmp_path / "out" / "r")
    assert [r["outcome"] for r in rows] == ["completed"] * 2 + ["failed"] * 2 + ["completed"] * 2
    assert rows[2]["final_cost_H"] is None and rows[2]["seed"] == 0
    assert not (tmp_path / "out" / "r" / "01_3_seed0").exists()


def test_the_table_as_typed_rows_a_dataframe_and_parquet(tmp_path, monkeypatch):
    pq = pytest.importorskip("pyarrow.parquet")
    monkeypatch.setattr(sweep, "PARQUET_ROWS", 6)
    s, out = _run(tmp_path)
    assert s["table_parquet"] == "r.parquet"
    rows = sweep_table.read_rows(out)
    assert pq.read_table(out / "r.parquet").to_pylist() == rows
    assert rows[0]["agents.sensing_radius_m"] == 2.5 and rows[0]["value"] == 2.5
    assert isinstance(rows[0]["n_targets"], int) and rows[0]["final_connected"] is True
    assert rows[0]["steps_to_settle"] is None  # never tracked in 5 steps
    frame = sweep_table.read_table(out)
    assert list(frame.columns) == list(sweep.columns(sweep.load_sweep(tmp_path / "s.toml")))
    assert str(frame["final_cost_H"].dtype) == "float64"
    assert str(frame["seed"].dtype) == "Int64" and str(frame["final_connected"].dtype) == \
        "boolean"
    assert frame["final_cost_H"].tolist() == [r["final_cost_H"] for r in rows]
    monkeypatch.setattr(sweep, "PARQUET_ROWS", 7)
    (tmp_path / "small").mkdir()
    s, out = _run(tmp_path / "small")
    assert s["table_parquet"] is None and not (out / "r.parquet").exists()


def test_a_large_table_without_pyarrow_is_the_csv_and_one_line(tmp_path, monkeypatch, capsys):
    import sys

    monkeypatch.setattr(sweep, "PARQUET_ROWS", 6)
    monkeypatch.setitem(sys.modules, "pyarrow", None)  # import pyarrow: ImportError
    s, out = _run(tmp_path)
    assert s["table_parquet"] is None and not (out / "r.parquet").exists()
    assert (out / "r.csv").exists()
    assert "6 rows, but no r.parquet: pyarrow is not installed" in capsys.readouterr().err


def test_a_local_sweep_never_loads_dask(tmp_path):
    """A whole local sweep (a pool of two processes) in a fresh interpreter: no dask,
    distributed or pyarrow in its sys.modules at the end."""
    import subprocess
    import sys

    path = write_sweep(tmp_path, TEXT.replace("seeds = [0, 1]", "seeds = [0]"))
    code = ("import json, sys\nfrom covtrack.supervisor.study import sweep\n"
            "if __name__ == '__main__':\n"
            f"    sw = sweep.load_sweep({str(path)!r})\n"
            f"    sweep.run_sweep(sw, {str(tmp_path / 'out')!r}, workers=2, progress=False)\n"
            "    print(json.dumps(sorted(sys.modules)))\n")
    (tmp_path / "probe.py").write_text(code)
    res = subprocess.run([sys.executable, str(tmp_path / "probe.py")], capture_output=True,
                         text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    loaded = json.loads(res.stdout.strip().splitlines()[-1])
    assert "covtrack.supervisor.study.sweep_exec" in loaded
    assert [m for m in loaded if m.split(".")[0] in ("dask", "distributed", "pyarrow")] == []


@pytest.mark.slow
@pytest.mark.integration
def test_ctrl_c_stops_the_local_pool_at_once_and_resume_finishes_it(tmp_path):
    """Ctrl-C in a terminal reaches the client and the pool's processes: the sweep stops
    without starting the queued cases (status 130), and --resume runs each missing case once."""
    import os
    import signal
    import subprocess
    import sys
    import time

    path = write_sweep(tmp_path, TEXT.replace("steps = 5", "steps = 800"))
    out = tmp_path / "out" / "r"
    cmd = [sys.executable, "-m", "covtrack.supervisor.cli", "sweep"]
    env = {**os.environ, "COVTRACK_PLOTS": "off"}
    p = subprocess.Popen([*cmd, str(path), "--workers", "2", "--out", str(tmp_path / "out"),
                          "--no-progress"], env=env, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, start_new_session=True)
    deadline = time.monotonic() + 120
    while len(ledger_lines(out)) < 1:
        assert time.monotonic() < deadline and p.poll() is None
        time.sleep(0.05)
    os.killpg(p.pid, signal.SIGINT)  # as the terminal sends it: to the whole process group
    _, err = p.communicate(timeout=60)
    assert p.returncode == 130 and f"covtrack sweep --resume {out} continues" in err
    done = [e["case"] for e in ledger_lines(out)]
    assert 1 <= len(done) < 6
    res = subprocess.run([*cmd, "--resume", str(out), "--workers", "2", "--no-progress"],
                         env=env, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    cases = [e["case"] for e in ledger_lines(out)]
    assert cases[:len(done)] == done and sorted(cases) == SLUGS


def test_the_api_resumes_a_sweep_of_the_same_file(tmp_path, monkeypatch):
    import covtrack

    path = write_sweep(tmp_path, TEXT)
    started = _fail_at(monkeypatch, 3.5, KeyboardInterrupt())
    with pytest.raises(sweep.SweepStopped, match="interrupted; 4/6 cases finished"):
        covtrack.sweep(path, out=tmp_path / "out", workers=1)
    monkeypatch.undo()
    started = _fail_at(monkeypatch, -1.0, RuntimeError())
    s = covtrack.sweep(path, out=tmp_path / "out", workers=1, resume=True)
    assert started == ["r-02_3p5_seed0", "r-02_3p5_seed1"]
    assert [c["outcome"] for c in s["cases"]] == ["completed"] * 6
    assert sorted(e["case"] for e in ledger_lines(tmp_path / "out" / "r")) == SLUGS
