"""Sweeps on a real ``dask.distributed`` cluster (a ``dask scheduler`` and two ``dask worker``
processes on 127.0.0.1, ``tests/support/dask_cluster.py``) against the local pool's: the same
table and run records bit for bit (timings aside), every case once when a worker is SIGKILLed
mid-case or the client is interrupted and ``--resume``d, a failing case named with its
parameters while the others complete, and the one-line refusals (no scheduler, a worker with
another covtrack) before anything is written."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from covtrack.supervisor.study import sweep
from tests.support.dask_cluster import FAULTS, OTHER_VERSION, start_cluster
from tests.support.dask_faults import CRASH_AT, RAISE_AT
from tests.support.sweeps import (
    assert_same_run_dirs,
    assert_same_tables,
    ledger_lines,
    write_sweep,
)

pytest.importorskip("distributed")
ROOT = Path(__file__).resolve().parents[1]
BASE = ROOT / "scenarios" / "base.toml"


def spec(name: str, values: str, steps: int, seeds: str = "") -> str:
    reps = f"\n[replicates]\nseeds = [{seeds}]\n" if seeds else ""
    return f"""
[sweep]
name = "{name}"
base = "{BASE}"
steps = {steps}
metric = "sum_dist_to_center"

[vary]
key = "agents.sensing_radius_m"
values = [{values}]
{reps}"""


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    c = start_cluster(tmp_path_factory.mktemp("dask"), 2, preload=FAULTS)
    yield c
    c.stop()


def _local(tmp: Path, text: str) -> Path:
    sw = sweep.load_sweep(write_sweep(tmp, text, "local.toml"))
    sweep.run_sweep(sw, tmp / "local", workers=1, progress=False)
    return tmp / "local" / sw.name


@pytest.mark.integration
def test_a_dask_sweep_equals_the_local_one(cluster, tmp_path):
    """Two worker processes, four centralised cases: the table and every run record are the
    local pool's; sweep.json says which worker ran each case, in one attempt."""
    text = spec("eq", "2.5, 3.0", 6, "0, 1")
    local = _local(tmp_path, text)
    sw = sweep.load_sweep(write_sweep(tmp_path, text))
    s = sweep.run_sweep(sw, tmp_path / "dask", dask=cluster.address, progress=False)
    out = tmp_path / "dask" / "eq"
    assert_same_tables(local, out, "eq.csv")
    assert_same_run_dirs(local, out, [c["run_dir"] for c in s["cases"]])
    workers = set(cluster.worker_pids())
    assert {c["executor"] for c in s["cases"]} == {"dask"}
    assert {c["worker"].split()[0] for c in s["cases"]} <= workers
    assert [c["attempts"] for c in s["cases"]] == [1, 1, 1, 1] and s["failed"] == []
    assert s["executor"]["scheduler"] == cluster.address and s["executor"]["workers"] == 2
    meta = json.loads((local / "sweep.json").read_text())
    assert meta["executor"]["executor"] == "local"
    assert {c["executor"] for c in meta["cases"]} == {"local"}


@pytest.mark.slow
@pytest.mark.integration
def test_a_worker_killed_mid_case_runs_it_again(cluster, tmp_path):
    """SIGKILL the worker running a case: the case runs again elsewhere (attempts 2), every
    case once, the same results."""
    text = spec("kill", "2.5, 2.75, 3.0, 3.25", 1500)
    local = _local(tmp_path, text)
    sw = sweep.load_sweep(write_sweep(tmp_path, text))
    out = tmp_path / "dask" / "kill"
    pids = cluster.worker_pids()
    box: dict = {}
    t = threading.Thread(target=lambda: box.update(s=sweep.run_sweep(
        sw, tmp_path / "dask", dask=cluster.address, progress=False)))
    t.start()
    with cluster.client() as c:
        deadline = time.monotonic() + 120
        while len(ledger_lines(out)) < 1:  # one case finished: the others are under way
            assert time.monotonic() < deadline and t.is_alive()
            time.sleep(0.05)
        running = c.run(lambda dask_worker: [str(k) for k in dask_worker.state.executing])
        addr, keys = next((a, k) for a, k in running.items() if k)
        os.kill(pids[addr], signal.SIGKILL)
    t.join(timeout=240)
    assert not t.is_alive()
    s = box["s"]
    killed = [c for c in s["cases"] if f"covtrack-case-{c['run_dir']}-" in keys[0]]
    assert len(killed) == 1 and killed[0]["attempts"] == 2
    assert sorted(c["attempts"] for c in s["cases"]) == [1, 1, 1, 2]
    assert [e["case"] for e in ledger_lines(out)].count(killed[0]["run_dir"]) == 1
    assert len(ledger_lines(out)) == 4 and s["failed"] == []
    assert_same_tables(local, out, "kill.csv")
    assert_same_run_dirs(local, out, [c["run_dir"] for c in s["cases"]])
    cluster.wait_for_workers(2)  # the nanny restarted the killed one


@pytest.mark.slow
@pytest.mark.integration
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGKILL], ids=["ctrl-c", "killed"])
def test_an_interrupted_client_resumes_with_every_case_once(cluster, tmp_path, sig):
    text = spec("res", "2.5, 2.75, 3.0, 3.25, 3.5, 3.75", 600)
    local = _local(tmp_path, text)
    path = write_sweep(tmp_path, text)
    out = tmp_path / "dask" / "res"
    cmd = [sys.executable, "-m", "covtrack.supervisor.cli", "sweep"]
    env = {**os.environ, "COVTRACK_PLOTS": "off"}
    client = subprocess.Popen([*cmd, str(path), "--dask", cluster.address, "--out",
                               str(tmp_path / "dask"), "--no-progress"], env=env,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while len(ledger_lines(out)) < 2:
        assert time.monotonic() < deadline and client.poll() is None
        time.sleep(0.05)
    client.send_signal(sig)
    _, err = client.communicate(timeout=60)
    done = {e["case"]: (out / e["case"] / "summary.json").read_bytes()
            for e in ledger_lines(out)}
    assert 2 <= len(done) < 6
    if sig == signal.SIGINT:
        assert client.returncode == 130 and f"covtrack sweep --resume {out}" in err
    res = subprocess.run([*cmd, "--resume", str(out), "--dask", cluster.address,
                          "--no-progress"], env=env, capture_output=True, text=True,
                         timeout=300)
    assert res.returncode == 0, res.stderr
    cases = [e["case"] for e in ledger_lines(out)]
    assert sorted(cases) == sorted(set(cases)) and len(cases) == 6
    for case, summary in done.items():  # kept, not run again
        assert (out / case / "summary.json").read_bytes() == summary
    assert_same_tables(local, out, "res.csv")


@pytest.mark.slow
@pytest.mark.integration
def test_a_lost_scheduler_stops_the_sweep_in_one_line_and_resume_finishes_it(tmp_path):
    text = spec("lost", "2.5, 2.75, 3.0, 3.25", 600)
    local = _local(tmp_path, text)
    path = write_sweep(tmp_path, text)
    out = tmp_path / "dask" / "lost"
    cmd = [sys.executable, "-m", "covtrack.supervisor.cli", "sweep"]
    env = {**os.environ, "COVTRACK_PLOTS": "off"}
    (tmp_path / "a").mkdir()
    first = start_cluster(tmp_path / "a", 1)
    try:
        client = subprocess.Popen([*cmd, str(path), "--dask", first.address, "--out",
                                   str(tmp_path / "dask"), "--no-progress"], env=env,
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        deadline = time.monotonic() + 120
        while len(ledger_lines(out)) < 1:
            assert time.monotonic() < deadline and client.poll() is None
            time.sleep(0.05)
        os.killpg(first.procs[0].pid, signal.SIGKILL)  # the scheduler
        _, err = client.communicate(timeout=120)
    finally:
        first.stop()
    assert client.returncode == 1
    lines = err.strip().splitlines()
    assert len(lines) == 1 and f"the Dask scheduler {first.address} stopped running" in lines[0]
    assert lines[0].endswith(f"covtrack sweep --resume {out} continues")
    done = len(ledger_lines(out))
    assert 1 <= done < 4
    (tmp_path / "b").mkdir()
    second = start_cluster(tmp_path / "b", 2)
    try:
        res = subprocess.run([*cmd, "--resume", str(out), "--dask", second.address,
                              "--no-progress"], env=env, capture_output=True, text=True,
                             timeout=300)
    finally:
        second.stop()
    assert res.returncode == 0, res.stderr
    assert sorted(e["case"] for e in ledger_lines(out)) == sorted(
        c["case"] for c in json.loads((out / "sweep_ledger.jsonl").read_text().splitlines()[0])
        ["cases"])
    assert_same_tables(local, out, "lost.csv")


@pytest.mark.slow
@pytest.mark.integration
def test_failing_cases_are_named_and_the_others_complete(tmp_path):
    """A case that raises every time and one that kills its worker every time: both in
    sweep.json's ``failed`` with their parameters and error, the exit status 1, the others
    complete."""
    cluster = start_cluster(tmp_path, 2, preload=FAULTS, allowed_failures=1)
    try:
        text = spec("fail", f"2.5, {RAISE_AT}, {CRASH_AT}, 3.5", 6)
        path = write_sweep(tmp_path, text)
        res = subprocess.run([sys.executable, "-m", "covtrack.supervisor.cli", "sweep",
                              str(path), "--dask", cluster.address, "--out",
                              str(tmp_path / "out"), "--no-progress"], capture_output=True,
                             text=True, timeout=300, env={**os.environ, "COVTRACK_PLOTS": "off"})
    finally:
        cluster.stop()
    assert res.returncode == 1, res.stderr
    meta = json.loads((tmp_path / "out" / "fail" / "sweep.json").read_text())
    assert [c["outcome"] for c in meta["cases"]] == ["completed", "failed", "failed",
                                                     "completed"]
    failed = {f["values"]["agents.sensing_radius_m"]: f for f in meta["failed"]}
    assert sorted(failed) == [RAISE_AT, CRASH_AT]
    assert "a case that always fails" in failed[RAISE_AT]["error"]
    assert failed[RAISE_AT]["attempts"] == 1
    assert failed[CRASH_AT]["error"].startswith("its worker died in each of 2 attempts")
    assert failed[CRASH_AT]["attempts"] == 2 and meta["executor"]["worker_retries"] == 1
    assert f"agents.sensing_radius_m = {RAISE_AT}" in res.stderr
    assert "2/4 cases completed" in res.stdout


@pytest.mark.slow
@pytest.mark.integration
def test_a_worker_with_another_covtrack_is_refused_before_anything_is_written(tmp_path):
    cluster = start_cluster(tmp_path, 1, preload=OTHER_VERSION)
    try:
        path = write_sweep(tmp_path, spec("v", "2.5", 4))
        res = subprocess.run([sys.executable, "-m", "covtrack.supervisor.cli", "sweep",
                              str(path), "--dask", cluster.address, "--out",
                              str(tmp_path / "out")], capture_output=True, text=True,
                             timeout=120)
    finally:
        cluster.stop()
    assert res.returncode == 2
    line = res.stderr.strip().splitlines()[-1]
    assert line.startswith(f"covtrack: error: --dask {cluster.address}: worker tcp://127.0.0.1:")
    assert "runs covtrack 0.0.1" in line and "install the same covtrack" in line
    assert not (tmp_path / "out").exists()


@pytest.mark.slow
@pytest.mark.integration
def test_distributed_cases_run_their_processes_on_the_worker_that_took_them(cluster, tmp_path):
    """--distributed --dask: each case's router, agents and targets start on its worker; the
    table is the local --distributed sweep's (the message counts aside: they vary with the
    timing of real processes, from one local run to the next as much)."""
    text = spec("dist", "2.5, 3.0", 5)
    sw = sweep.load_sweep(write_sweep(tmp_path, text))
    sweep.run_sweep(sw, tmp_path / "local", distributed=True, progress=False)
    s = sweep.run_sweep(sw, tmp_path / "dask", distributed=True, dask=cluster.address,
                        progress=False)
    assert s["mode"] == "distributed" and [c["outcome"] for c in s["cases"]] == ["completed"] * 2
    assert {c["worker"].split()[0] for c in s["cases"]} <= set(cluster.worker_pids())
    for c in s["cases"]:
        summary = json.loads((tmp_path / "dask" / "dist" / c["run_dir"] / "summary.json")
                             .read_text())
        assert summary["mode"] == "distributed"
    assert_same_tables(tmp_path / "local" / "dist", tmp_path / "dask" / "dist", "dist.csv",
                       ignore=("msgs_",))


@pytest.mark.slow
@pytest.mark.integration
def test_the_api_takes_a_client_and_leaves_it_open(cluster, tmp_path):
    import covtrack

    text = spec("api", "2.5, 3.0", 6)
    local = _local(tmp_path, text)
    with cluster.client() as client:
        s = covtrack.sweep(write_sweep(tmp_path, text), out=tmp_path / "dask", dask=client)
        assert client.status == "running"  # the caller's client: not closed by the sweep
        assert sorted(client.run(os.getpid)) == sorted(cluster.worker_pids())
    assert {c["executor"] for c in s["cases"]} == {"dask"}
    assert_same_tables(local, Path(s["path"]), "api.csv")


@pytest.mark.slow
@pytest.mark.integration
def test_dask_local_runs_a_local_cluster_of_workers_processes(tmp_path):
    text = spec("loc", "2.5, 3.0, 3.5", 6)
    local = _local(tmp_path, text)
    path = write_sweep(tmp_path, text)
    res = subprocess.run([sys.executable, "-m", "covtrack.supervisor.cli", "sweep", str(path),
                          "--dask", "local", "--workers", "2", "--out", str(tmp_path / "dask")],
                         capture_output=True, text=True, timeout=300,
                         env={**os.environ, "COVTRACK_PLOTS": "off"})
    assert res.returncode == 0, res.stderr
    assert "dask: 2 worker(s) on tcp://127.0.0.1:" in res.stderr
    assert "3/3 cases" in res.stderr  # the client's progress bar
    out = tmp_path / "dask" / "loc"
    meta = json.loads((out / "sweep.json").read_text())
    assert meta["executor"]["workers"] == 2 and meta["executor"]["worker_retries"] == 2
    assert_same_tables(local, out, "loc.csv")


def test_an_unreachable_scheduler_is_one_line_before_anything_is_written(tmp_path, capsys,
                                                                          monkeypatch):
    import socket

    from covtrack.supervisor import cli
    from covtrack.supervisor.study import sweep_dask

    monkeypatch.setattr(sweep_dask, "CONNECT_TIMEOUT_S", 1.5)
    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        address = f"tcp://127.0.0.1:{s.getsockname()[1]}"
    path = write_sweep(tmp_path, spec("u", "2.5", 4))
    t0 = time.monotonic()
    status = cli.main(["sweep", str(path), "--dask", address, "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and time.monotonic() - t0 < 30
    assert len(err) == 1 and err[0].startswith(
        f"covtrack: error: --dask {address}: no Dask scheduler answered within 1.5 s")
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(("argv", "message"), [
    (["--dask", "tcp://127.0.0.1:8786", "--workers", "2"], "--workers: the workers of the "
     "scheduler tcp://127.0.0.1:8786 run the cases"),
    (["--dask", "not an address"], "--dask 'not an address': expected a scheduler address"),
])
def test_bad_dask_flags_are_one_line(tmp_path, capsys, argv, message):
    from covtrack.supervisor import cli

    path = write_sweep(tmp_path, spec("b", "2.5", 4))
    assert cli.main(["sweep", str(path), *argv, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]
    assert not (tmp_path / "o").exists()
