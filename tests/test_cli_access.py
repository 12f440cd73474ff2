"""The access flags through the command line: bad inputs are one line, exit 2, nothing written;
``--open`` runs open with a warning; a child's credentials arrive through its pipe only."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from covtrack.runtime import access
from covtrack.runtime.access import Credentials, RunAccess
from covtrack.supervisor import cli_access
from covtrack.supervisor.cli import build_parser

CLI = [sys.executable, "-m", "covtrack"]
ROOT = Path(__file__).resolve().parents[1]


def _secret(tmp_path: Path, text: str = "0123456789abcdef0123", mode: int = 0o600,
            name: str = "secret") -> Path:
    path = tmp_path / name
    path.write_text(text)
    path.chmod(mode)
    return path


def _args(*argv: str):
    return build_parser().parse_args(list(argv))


def test_a_process_derives_its_own_password_from_the_secret(tmp_path):
    secret = _secret(tmp_path)
    args = _args("agent", "--run-id", "r", "--id", "3", "--scenario", "s.toml",
                 "--secret-file", str(secret))
    cred = cli_access.process_credentials(args, ("agent", 3))
    derived = RunAccess.derive(access.read_secret(secret), None, [("agent", 3)])
    assert cred == derived.credentials(("agent", 3))
    args = _args("agent", "--run-id", "r", "--id", "3", "--scenario", "s.toml")
    assert cli_access.process_credentials(args, ("agent", 3)) is None


def test_credentials_from_the_pipe_must_be_the_process_s_own():
    fd = access.pipe_with(Credentials("agent-2", "pw").to_json())
    args = _args("agent", "--run-id", "r", "--id", "3", "--scenario", "s.toml",
                 "--credentials-fd", str(fd))
    with pytest.raises(ValueError, match=f"--credentials-fd {fd}: credentials of agent-2, "
                                         "not of agent-3"):
        cli_access.process_credentials(args, ("agent", 3))
    fd = access.pipe_with("not json")
    args = _args("target", "--run-id", "r", "--id", "0", "--scenario", "s.toml",
                 "--credentials-fd", str(fd))
    with pytest.raises(ValueError, match=f"--credentials-fd {fd}: "):
        cli_access.process_credentials(args, ("target", 0))


def test_a_router_with_a_secret_admits_the_run_s_processes(tmp_path):
    secret = _secret(tmp_path)
    args = _args("router", "--secret-file", str(secret), "--agents", "2", "--targets", "1",
                 "--run-id", "lab1")
    acc = cli_access.router_access(args)
    assert (acc.run_id, sorted(acc.passwords)) == ("lab1", ["agent-0", "agent-1",
                                                             "supervisor-0", "target-0"])
    assert acc == RunAccess.derive(access.read_secret(secret), "lab1", access.processes(2, 1))


@pytest.mark.parametrize("extra, message", [
    (["--agents", "2"], "--targets: with --secret-file, give the number"),
    (["--agents", "-1", "--targets", "1"], "--agents: with --secret-file"),
    (["--agents", "1", "--targets", "10001"], r"--targets: .*\(0 to 10000\), got 10001"),
    (["--agents", "1", "--targets", "1", "--run-id", "a/b"], "invalid run id"),
])
def test_a_router_with_a_secret_needs_its_users(tmp_path, extra, message):
    args = _args("router", "--secret-file", str(_secret(tmp_path)), *extra)
    with pytest.raises(ValueError, match=message):
        cli_access.router_access(args)


def test_a_router_without_a_secret_is_open_and_says_so(capsys):
    assert cli_access.router_access(_args("router")) is None
    assert "warning: router started without --secret-file" in capsys.readouterr().err
    with pytest.raises(ValueError, match="need --secret-file"):
        cli_access.router_access(_args("router", "--agents", "3"))


def _cli(*argv: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([*CLI, *argv], cwd=cwd, capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize("case", ["open+secret", "readable", "short", "missing",
                                  "router-open-readable"])
def test_bad_access_inputs_are_one_line_exit_2_nothing_written(tmp_path, case):
    base = str(ROOT / "scenarios/base.toml")
    out = tmp_path / "runs"
    run = ["run", base, "--out", str(out), "--run-id", "x", "--rerun", "off"]
    argv, expect = {
        "open+secret": ([*run, "--open", "--secret-file", str(_secret(tmp_path))],
                        "--open: contradicts --secret-file"),
        "readable": ([*run, "--secret-file", str(_secret(tmp_path, mode=0o644, name="s644"))],
                     "readable by other users (mode 0644); chmod 600"),
        "short": ([*run, "--secret-file", str(_secret(tmp_path, "abc", name="short"))],
                  "at least 16 characters, found 3"),
        "missing": ([*run, "--secret-file", str(tmp_path / "nope")], "No such file"),
        "router-open-readable": (["router", "--secret-file",
                                  str(_secret(tmp_path, mode=0o604, name="s604")),
                                  "--agents", "1", "--targets", "1"], "mode 0604"),
    }[case]
    proc = _cli(*argv, cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("covtrack: error: ") and expect in lines[0]
    assert not out.exists()


@pytest.mark.integration
def test_an_open_run_warns_and_admits_anybody(tmp_path):
    proc = _cli("run", str(ROOT / "scenarios/base.toml"), "--set", "run.steps=2", "--open",
                "--out", str(tmp_path), "--run-id", "o1", "--rerun", "off", "--no-progress",
                cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "covtrack: warning: --open: this run's router admits anybody" in proc.stderr
    summary = json.loads((tmp_path / "o1" / "summary.json").read_text())
    assert (summary["outcome"], summary["access"]) == ("completed", "open")
    assert "(open to anybody)" in (tmp_path / "o1" / "logs" / "router.log").read_text()


def test_no_secret_on_a_child_s_command_line(tmp_path, monkeypatch):
    """What ``ps`` shows of a child: its argv carries an fd number, never a password."""
    from covtrack.supervisor.run.fleet import Fleet

    started = []
    monkeypatch.setattr(subprocess, "Popen", lambda argv, **kw: started.append((argv, kw)))
    fleet = Fleet(tmp_path)
    cred = Credentials("agent-0", "s3cret-password-of-the-agent")
    fleet.spawn("agent-0", ["covtrack", "agent"], cred.to_json())
    (argv, kw), = started
    assert not any("s3cret" in a for a in argv)
    assert argv[-1] == f"--credentials-fd={kw['pass_fds'][0]}"
    assert "env" not in kw  # the environment is inherited as it is: nothing added
