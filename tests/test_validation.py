"""Everything is validated before anything starts: bad inputs through the real command line.

Each bad input must give ONE line ``covtrack: error: ...`` on stderr naming the flag, key or file
and the value, exit status 2, and write nothing (no run directory, no sweep folder). The cases run
``covtrack.supervisor.cli.main`` in this process (the real parser and commands; the checks come
before any process is spawned), a few run ``python -m covtrack`` to see the real stderr. The list
of bad inputs is docs/faults.md's "Bad inputs" table.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from covtrack.common.scenario import schema
from covtrack.common.scenario.validate import BOUNDS, Bound
from covtrack.supervisor import preflight
from covtrack.supervisor.cli import build_parser, main
from covtrack.supervisor.cli_args import fault_overrides
from covtrack.supervisor.output.compare import compare_runs
from covtrack.supervisor.output.rundir import read_metrics

ROOT = Path(__file__).resolve().parents[1]
BASE = str(ROOT / "scenarios" / "base.toml")
SWEEP = str(ROOT / "scenarios" / "sweeps" / "comm_radius.toml")
GRID = ["--set", "agents.positions=[]"]  # with agents.count: the grid layout

RUN_CASES = [  # (extra args of `covtrack run BASE`, expected fragment of the one line)
    (["--connect-timeout-ms", "0"],
     "--connect-timeout-ms: must be a finite number > 0 and <= 86400000, got 0"),
    (["--centralized", "--set", "agents.comm_radius_m=1e308"],
     "agents.comm_radius_m: must be <= 1e6, got 1e+308"),
    (["--centralized", "--set", "agents.sensing_radius_m=1e7"],
     "agents.sensing_radius_m: must be <= 1e6, got 10000000.0"),
    (["--centralized", "--set", "agents.positions=[[1e308, 0.0], [0.0, 0.0]]"],
     "agents.positions[0]: must be <= 1e6, got [1e+308, 0.0]"),
    (["--centralized", "--set", "agents.count=10000", *GRID],
     "agents.count: must be <= 1000, got 10000"),
    (["--centralized", "--set", "run.steps=1000000"], "run.steps: must be <= 100000, got 1000000"),
    (["--centralized", "--set", "run.seed=-1"], "run.seed: must be >= 0, got -1"),
    (["--centralized", "--set", "run.seed=99999999999999999999"],
     "run.seed: must be <= 9223372036854775807"),
    (["--centralized", "--set", "agents.dt_s=1e9"], "agents.dt_s: must be <= 3600"),
    (["--centralized", "--set", "agents.max_speed_m_per_s=0"],
     "agents.max_speed_m_per_s: must be > 0, got 0.0"),
    (["--centralized", "--set", "tracking.density_sigma2=1e300"],
     "tracking.density_sigma2: must be <= 1e12"),
    (["--centralized", "--set", "tracking.area=[0, 1e9, 0, 1]"],
     "tracking.area[1]: must be <= 1e6, got 1000000000.0"),
    (["--centralized", "--set", "targets.formation.rows=1000000"],
     "targets.formation.rows: must be <= 1000, got 1000000"),
    (["--centralized", "--set", "targets.formation.rows=100",
      "--set", "targets.formation.cols=100"],
     "targets.formation: at most 1000 targets, got 10000"),
    (["--centralized", "--set", "targets.formation.spacing_m=1e308"],
     "targets.formation.spacing_m: must be <= 1e6"),
    (["--centralized", "--set", "targets.motion.velocity_m_per_step=[1e300, 0.0]"],
     "targets.motion.velocity_m_per_step[0]: must be <= 1e6"),
    (["--centralized", "--set", "faults.max_attempts=1000"], "faults.max_attempts: must be <= 100"),
    (["--centralized", "--set", "faults.lease_ms=99999999"], "faults.lease_ms: must be <= 3600000"),
    (["--centralized", "--kill", "agent:99@step:2"],
     "faults.kill[0]: no such process: the scenario has 6 agents (ids 0 to 5), got 'agent:99'"),
    (["--centralized", "--kill", "target:12@step:2"],
     "faults.kill[0]: no such process: the scenario has 12 targets (ids 0 to 11)"),
    (["--centralized", "--kill", "supervisor:0@step:2"],
     "faults.kill[0]: the supervisor cannot be killed"),
    (["--centralized", "--kill", "agent:1@step:999"],
     "faults.kill[0]: step 999 is not a step of the run (steps 0 to 59)"),
    (["--centralized", "--set", 'faults.nodes=[{node = "agent:99", loss = 0.5}]'],
     "faults.nodes[0].node: no such process"),
    (["--centralized", "--set", 'faults.links=[{src = "agent:1", dst = "supervisor:1"}]'],
     "faults.links[0].dst: no such process: the scenario has 1 supervisor"),
    (["--step-timeout", "nan"],
     "--step-timeout: must be a finite number > 0 and <= 86400, got nan"),
    (["--step-timeout", "inf"], "--step-timeout: must be a finite number > 0"),
    (["--step-timeout", "0"], "--step-timeout: must be a finite number > 0 and <= 86400, got 0.0"),
    (["--step-timeout", "-1"], "--step-timeout: must be a finite number > 0"),
    (["--lease-ms", "0"], "--lease-ms: must be in [100, 3600000], got 0"),
    (["--lease-ms", "-5"], "--lease-ms: must be in [100, 3600000], got -5"),
    (["--run-id", ""], "--run-id: invalid run id ''"),
    (["--run-id", "../../escape"], "--run-id: invalid run id '../../escape'"),
    (["--run-id", "a/b"], "--run-id: invalid run id 'a/b'"),
    (["--centralized", "--run-id", "../x"], "--run-id: invalid run id '../x'"),
    (["--set", "agents.count=600", *GRID],
     "agents + targets = 612: a distributed run starts one process each, at most 500"),
    (["--set", "agents.count=400", *GRID, "--set", "targets.formation.rows=20",
      "--set", "targets.formation.cols=10"], "agents + targets = 600"),
    (["-e", "tcp/127.0.0.1:1", "-e", "tcp/127.0.0.1:2"],
     "--connect: this command connects to one router, got 2"),
    (["--zenoh-config", "/nonexistent/z.json5"], "--zenoh-config: /nonexistent/z.json5: not a"),
    (["--rerun-connect", "rerun+http://127.0.0.1:9876/proxy"],
     "--rerun-connect: needs --rerun connect, got --rerun off"),
    # the network information model and best-effort delivery
    (["--centralized", "--set", "tracking.information=radio"],
     "tracking.information: must be one of ('service', 'network'), got 'radio'"),
    (["--centralized", "--set", "tracking.informaton=network"],
     "tracking.informaton: unknown key (value 'network'); did you mean tracking.information?"),
    (["--centralized", "--delivery", "sometimes"],
     "faults.delivery: must be reliable or best-effort, got 'sometimes'"),
    (["--centralized", "--set", "faults.delivery=best_effort"],
     "faults.delivery: must be reliable or best-effort, got 'best_effort'"),
    (["--centralized", "--delivery", "best-effort", "--deadline-ms", "-1"],
     "faults.deadline_ms: must be >= 0, got -1.0"),
    (["--centralized", "--deadline-ms", "nan"],
     "faults.deadline_ms: must be a finite number, got nan"),
    (["--centralized", "--set", "faults.deadline_ms=1e9"],
     "faults.deadline_ms: must be <= 3600000, got 1000000000.0"),
    (["--centralized", "--delivery", "best-effort", "--max-age-steps", "-1"],
     "faults.max_age_steps: must be >= 0, got -1"),
    (["--centralized", "--set", "faults.max_age_steps=1.5"],
     "faults.max_age_steps: expected an integer, got 1.5"),
    (["--centralized", "--set", "faults.max_age_steps=1000000"],
     "faults.max_age_steps: must be <= 100000, got 1000000"),
]


def _one_line(err: str, fragment: str) -> None:
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("covtrack: error: "), err
    assert fragment in lines[0], f"{fragment!r} not in {lines[0]!r}"


def _nothing_in(out: Path) -> None:
    assert not out.exists() or not any(out.iterdir()), sorted(out.rglob("*"))


@pytest.mark.parametrize(("extra", "says"), RUN_CASES, ids=[c[1][:40] for c in RUN_CASES])
def test_run_rejects_before_anything_starts(tmp_path, capsys, extra, says):
    out = tmp_path / "runs"
    rc = main(["run", BASE, "--out", str(out), "--rerun", "off", "--no-progress", *extra])
    assert rc == 2
    _one_line(capsys.readouterr().err, says)
    _nothing_in(out)
    assert not (tmp_path / "escape").exists() and not (tmp_path.parent / "escape").exists()


@pytest.mark.parametrize(("argv", "says"), [
    (["run", "bse"], "bse: file not found; did you mean "),
    (["sweep", "bogus"], "bogus: file not found; `covtrack scenarios` lists the shipped ones"),
    (["sweep", SWEEP, "--seeds", "3-1"], "--seeds: expected at least one seed, got []"),
    (["plot", "/nonexistent/run"], "/nonexistent/run: not a run directory (no such directory)"),
])
def test_names_and_seeds_are_checked_before_anything_starts(tmp_path, capsys, argv, says):
    out = tmp_path / "runs"
    extra = [] if argv[0] == "plot" else ["--out", str(out)]
    assert main([*argv, *extra]) == 2
    _one_line(capsys.readouterr().err, says)
    _nothing_in(out)


def test_out_that_is_a_file_or_under_a_file(tmp_path, capsys):
    f = tmp_path / "afile"
    f.write_text("x")
    for out, says in ((f, f"--out: {f}: is a file, not a directory"),
                      (f / "sub", f"--out: {f / 'sub'}: cannot be created: {f} is a file")):
        assert main(["run", BASE, "--centralized", "--out", str(out), "--no-progress"]) == 2
        _one_line(capsys.readouterr().err, says)
    assert f.read_text() == "x"


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only directories")
def test_out_read_only(tmp_path, capsys):
    ro = tmp_path / "ro"
    ro.mkdir(mode=0o555)
    assert main(["run", BASE, "--centralized", "--out", str(ro / "runs")]) == 2
    _one_line(capsys.readouterr().err, "is not writable")
    _nothing_in(ro)


def test_existing_run_directory_is_not_overwritten(tmp_path, capsys):
    run = tmp_path / "runs" / "r1"
    run.mkdir(parents=True)
    (run / "steps.jsonl").write_text('{"step": 0}\n')
    assert main(["run", BASE, "--centralized", "--out", str(tmp_path / "runs"),
                 "--run-id", "r1"]) == 2
    _one_line(capsys.readouterr().err, "r1: a run directory already exists there")
    assert sorted(p.name for p in run.iterdir()) == ["steps.jsonl"]


def test_run_connect_timeout_reaches_the_runner():
    args = build_parser().parse_args(["run", BASE, "--connect-timeout-ms", "5"])
    assert args.connect_timeout_ms == 5


def test_run_lease_ms_sets_the_scenarios_lease():
    args = build_parser().parse_args(["run", BASE, "--lease-ms", "2500"])
    assert schema.load(args.scenario, fault_overrides(args)).faults.lease_ms == 2500
    args = build_parser().parse_args(["run", BASE])
    assert args.lease_ms is None
    assert schema.load(args.scenario, fault_overrides(args)).faults.lease_ms == 1000


SUPERVISOR_CASES = [
    (["--run-id", ""], "--run-id: invalid run id ''"),
    (["--run-id", "../up"], "--run-id: invalid run id '../up'"),
    (["--run-id", "ok", "--connect-timeout-ms", "0"],
     "--connect-timeout-ms: must be a finite number > 0 and <= 86400000, got 0"),
    (["--run-id", "ok", "--connect-timeout-ms", "-1"], "--connect-timeout-ms: must be"),
    (["--run-id", "ok", "--lease-ms", "0"], "--lease-ms: must be in [100, 3600000], got 0"),
    (["--run-id", "ok", "--process-timeout", "nan"],
     "--process-timeout: must be a finite number > 0 and <= 86400, got nan"),
]


@pytest.mark.parametrize(("extra", "says"), SUPERVISOR_CASES)
def test_supervisor_rejects_before_anything_starts(tmp_path, capsys, extra, says):
    out = tmp_path / "runs"
    assert main(["supervisor", BASE, "--out", str(out), "--no-progress", *extra]) == 2
    _one_line(capsys.readouterr().err, says)
    _nothing_in(out)


def test_supervisor_out_is_a_file(tmp_path, capsys):
    f = tmp_path / "afile"
    f.write_text("")
    assert main(["supervisor", BASE, "--run-id", "ok", "--out", str(f)]) == 2
    _one_line(capsys.readouterr().err, "--out: ")


SWEEP_CASES = [
    (["--workers", "0"], "--workers: must be in [1, 256], got 0"),
    (["--workers", "-3"], "--workers: must be in [1, 256], got -3"),
    (["--workers", "100000"], "--workers: must be in [1, 256], got 100000"),
    (["--distributed", "--workers", "2"], "--workers: --distributed runs one case at a time"),
    (["--distributed", "--set", "agents.count=600", *GRID], "agents + targets = 612"),
    (["--steps", "0"], "sweep.steps: must be >= 1, got 0"),
    (["--steps", "1000000"], "run.steps: must be <= 100000, got 1000000"),
]


@pytest.mark.parametrize(("extra", "says"), SWEEP_CASES)
def test_sweep_rejects_before_anything_starts(tmp_path, capsys, extra, says):
    out = tmp_path / "sweeps"
    assert main(["sweep", SWEEP, "--out", str(out), "--no-progress", *extra]) == 2
    _one_line(capsys.readouterr().err, says)
    _nothing_in(out)


@pytest.mark.parametrize("content", [b"\x00\xff\xfe\x80binary", b'[sweep]\nname = "\xff"\n'])
def test_binary_sweep_or_scenario_file_is_named(tmp_path, capsys, content):
    f = tmp_path / "bin.toml"
    f.write_bytes(content)
    assert main(["sweep", str(f), "--out", str(tmp_path / "o")]) == 2
    _one_line(capsys.readouterr().err, f"{f}: not UTF-8 text")
    assert main(["run", str(f), "--centralized", "--out", str(tmp_path / "o")]) == 2
    _one_line(capsys.readouterr().err, f"{f}: not UTF-8 text")
    _nothing_in(tmp_path / "o")


def test_sweep_file_that_is_a_directory(tmp_path, capsys):
    assert main(["sweep", str(tmp_path), "--out", str(tmp_path / "o")]) == 2
    _one_line(capsys.readouterr().err, f"{tmp_path}: cannot read the file")


def test_sweep_out_is_a_file(tmp_path, capsys):
    f = tmp_path / "afile"
    f.write_text("")
    assert main(["sweep", SWEEP, "--out", str(f)]) == 2
    _one_line(capsys.readouterr().err, f"--out: {f}: is a file, not a directory")


# --- reading a run directory: compare, resume, sweep's metrics -------------------------------

RECORD = {"step": 0, "mst_edges": [], "targets": [], "agents": []}


def _run_dir(path: Path, lines: list[bytes]) -> Path:
    path.mkdir(parents=True)
    (path / "steps.jsonl").write_bytes(b"".join(line + b"\n" for line in lines))
    (path / "scenario.toml").write_text(schema.dumps(schema.load(BASE)))
    return path


GOOD = json.dumps(RECORD).encode()
CORRUPT = [  # (line 2 of steps.jsonl, expected fragment)
    (b'{"step": 1, "agents": [', "line 2: not a JSON record"),
    (b"\xff\xfe garbage", "line 2: not UTF-8 text"),
    (b"[1, 2, 3]", "line 2: not a step record (no integer 'step')"),
]


@pytest.mark.parametrize(("bad", "says"), CORRUPT)
def test_compare_names_the_file_and_line(tmp_path, capsys, bad, says):
    a = _run_dir(tmp_path / "a", [GOOD, GOOD])
    b = _run_dir(tmp_path / "b", [GOOD, bad])
    assert main(["compare", str(a), str(b)]) == 2
    _one_line(capsys.readouterr().err, f"{b / 'steps.jsonl'}: {says}")


def test_compare_record_without_its_keys(tmp_path, capsys):
    a = _run_dir(tmp_path / "a", [GOOD])
    b = _run_dir(tmp_path / "b", [b'{"step": 0}'])
    assert main(["compare", str(a), str(b)]) == 2
    _one_line(capsys.readouterr().err, "line 1: not a complete step record (KeyError")


@pytest.mark.parametrize(("bad", "says"), CORRUPT[:2])
def test_resume_names_the_file_and_line(tmp_path, capsys, bad, says):
    run = _run_dir(tmp_path / "r", [GOOD, bad, GOOD])
    before = (run / "steps.jsonl").read_bytes()
    assert main(["resume", str(run), "--no-progress", "--no-low-latency"]) == 2
    _one_line(capsys.readouterr().err, f"{run / 'steps.jsonl'}: {says}")
    assert (run / "steps.jsonl").read_bytes() == before  # not cut
    assert not (run / "logs").exists()


def test_torn_last_line_is_still_left_out(tmp_path):
    run = _run_dir(tmp_path / "a", [GOOD])
    with open(run / "steps.jsonl", "ab") as f:
        f.write(b'{"step": 1, "ag')
    assert compare_runs(run, run) == []


def test_metrics_csv_cell_that_is_not_a_number(tmp_path):
    (tmp_path / "metrics.csv").write_text("step,cost_H\n0,1.5\n1,oops\n")
    with pytest.raises(schema.ScenarioError, match=r"metrics.csv: line 3: not a row of numbers"):
        read_metrics(tmp_path)


# --- the machine's limits, the docs ------------------------------------------------------------

def test_machine_limit_names_the_limit():
    limits = [("RLIMIT_NPROC (ulimit -u)", 4096, 100), ("/sys/fs/cgroup/x/pids.max", 300, 250)]
    assert preflight.machine_limit(40, limits) is None
    text = preflight.machine_limit(190, limits)
    assert text == ("the run needs about 190 more tasks (10 threads per process), but "
                    "/sys/fs/cgroup/x/pids.max = 300 and 250 are in use")
    assert "RLIMIT_NPROC (ulimit -u) = 4096" in preflight.machine_limit(4000, limits)


def test_one_line_on_the_real_stderr(tmp_path):
    out = tmp_path / "runs"
    cmd = [sys.executable, "-m", "covtrack", "run", BASE, "--out", str(out), "--run-id",
           "../../escape", "--no-progress"]
    proc = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert proc.stderr == ("covtrack: error: --run-id: invalid run id '../../escape': expected "
                           "one or more of [A-Za-z0-9_-]\n")
    assert not out.exists()


def _doc_allowed() -> dict[tuple[str, str], str]:
    cells, table = {}, None
    for line in (ROOT / "docs" / "scenarios.md").read_text().splitlines():
        head = re.fullmatch(r"###\s+`\[([a-z0-9_.]+)\]`\s*", line)
        if head:
            table = head.group(1)
        elif line.startswith("#"):
            table = None
        elif table and line.startswith("| `"):
            row = [c.strip() for c in line.strip().strip("|").split("|")]
            cells[(table, row[0].strip("`"))] = row[3]
    return cells


def test_docs_show_every_bound():
    allowed = _doc_allowed()
    for table, bounds in BOUNDS.items():
        for key, bound in bounds.items():
            assert bound.text() in allowed[(table, key)], (table, key, bound.text())


def test_bound_text_and_problems():
    b = Bound(0, 1e6, low_open=True)
    assert (b.text(), b.problem(0.0), b.problem(2e6), b.problem(1e6)) == (
        "(0, 1e6]", "must be > 0", "must be <= 1e6", None)
    assert Bound(-1e6, 1e6).problem(-2e6) == "must be >= -1e6"
