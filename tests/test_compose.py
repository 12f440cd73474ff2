"""docker-compose.yml: generated, valid, and — run as local processes — equal to the reference.

No Docker engine is needed. The committed file must be exactly what ``covtrack compose
scenarios/base.toml`` writes (regenerate it when this fails). The integration test reads the
file, starts every service's command as a local process (router host -> 127.0.0.1 and a free
port, mounted paths -> a temporary scenario with fewer steps and a temporary runs folder,
``${VAR:-default}`` interpolated as compose does), and compares the run with the centralised
one. Debian's ``docker-compose config`` and PyYAML check the file when they are installed.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from covtrack.common.scenario.schema import dumps as dump_scenario
from covtrack.common.scenario.schema import load
from covtrack.runtime.router import free_port
from covtrack.runtime.session import (
    apply_zenoh_config_file,
    client_config,
    open_session,
    router_config,
)
from covtrack.supervisor.deploy import compose
from covtrack.supervisor.output.compare import compare_runs
from covtrack.supervisor.run.central import run_centralized

ROOT = Path(__file__).resolve().parents[1]
COMPOSE_FILE = ROOT / "docker-compose.yml"
SYSTEM_PYTHON = "/usr/bin/python3"
STEPS = 10


def _args(**kw) -> argparse.Namespace:
    base = {"scenario": "scenarios/base.toml", "output": "docker-compose.yml",
            "run_id": compose.RUN_ID, "robot_image": compose.ROBOT_IMAGE,
            "supervisor_image": compose.SUPERVISOR_IMAGE, "check": False}
    return argparse.Namespace(**{**base, **kw})


def _doc() -> dict:
    return compose.loads(COMPOSE_FILE.read_text(encoding="utf-8"))


# -- the file -------------------------------------------------------------------------------
def test_committed_file_is_the_generators_output(monkeypatch):
    monkeypatch.chdir(ROOT)
    assert COMPOSE_FILE.read_text(encoding="utf-8") == compose.render(_args()), (
        "docker-compose.yml is stale: run covtrack compose scenarios/base.toml")
    assert compose.cmd_compose(_args(check=True)) == 0


def test_one_service_per_process_with_explicit_ids():
    services = _doc()["services"]
    sc = load(ROOT / "scenarios/base.toml")
    robots = [f"agent-{i}" for i in range(sc.n_agents)]
    robots += [f"target-{t}" for t in range(sc.n_targets)]
    assert list(services) == ["router", "supervisor", *robots]
    assert services["router"]["command"] == [
        "router", "-l", "tcp/0.0.0.0:7447", "--secret-file", "/run/secrets/covtrack_secret",
        "--run-id", "${COVTRACK_RUN_ID:-compose}", "--agents", "6", "--targets", "12"]
    # closed: one compose secret, in every service, read by every process (docs/security.md)
    assert _doc()["secrets"] == {
        "covtrack_secret": {"file": "${COVTRACK_SECRET_FILE:-./secrets/covtrack.key}"}}
    for name, service in services.items():
        assert service["secrets"] == ["covtrack_secret"], name
        assert service["user"] == "${COVTRACK_UID:-1000}:${COVTRACK_GID:-1000}", name
        cmd = service["command"]
        assert cmd[cmd.index("--secret-file") + 1] == "/run/secrets/covtrack_secret", name
    assert services["router"]["ports"] == ["${COVTRACK_PORT:-7447}:7447"]
    assert services["supervisor"]["image"] == "covtrack-supervisor"
    assert {services[name]["image"] for name in ["router", *robots]} == {"covtrack-robot"}
    for name in ["supervisor", *robots]:
        cmd = services[name]["command"]
        assert cmd[cmd.index("-e") + 1] == "tcp/${COVTRACK_ROUTER:-router}:7447"
        assert int(cmd[cmd.index("--connect-timeout-ms") + 1]) >= 30_000
        assert cmd[cmd.index("--run-id") + 1] == "${COVTRACK_RUN_ID:-compose}"
        assert services[name]["depends_on"]["router"] == {"condition": "service_healthy"}
        assert "./scenarios/base.toml:/covtrack/scenarios/base.toml:ro" in services[name][
            "volumes"]
        if name != "supervisor":
            kind, i = name.split("-")
            assert cmd[:1] == [kind] and cmd[cmd.index("--id") + 1] == i
    assert set(services["supervisor"]["depends_on"]) == {"router", *robots}
    # two networks joined only through the router (robots and supervisor on different hosts)
    assert _doc()["networks"] == {"robots": {}, "control": {}}
    assert services["router"]["networks"] == ["robots", "control"]
    assert services["supervisor"]["networks"] == ["control"]
    assert {n for name in robots for n in services[name]["networks"]} == {"robots"}
    assert "./runs:/covtrack/runs" in services["supervisor"]["volumes"]


def test_other_scenarios_need_no_hand_editing(tmp_path):
    doc = compose.build(ROOT / "scenarios/triangle.toml", base=ROOT, robot_image="lab/robot:1",
                        supervisor_image="lab/sup:1", run_id="tri")
    sc = load(ROOT / "scenarios/triangle.toml")
    assert len(doc["services"]) == 2 + sc.n_agents + sc.n_targets
    images = {name: s["image"] for name, s in doc["services"].items()}
    assert images.pop("supervisor") == "lab/sup:1"
    assert set(images.values()) == {"lab/robot:1"}
    assert "${COVTRACK_RUN_ID:-tri}" in doc["services"]["agent-0"]["command"]
    out = tmp_path / "deploy" / "compose.yml"
    out.parent.mkdir()
    doc = compose.build(ROOT / "scenarios/triangle.toml", base=out.parent)
    mount = doc["services"]["agent-0"]["volumes"][0]
    assert (out.parent / mount.split(":")[0]).resolve() == ROOT / "scenarios/triangle.toml"


def test_dumps_loads_round_trip_and_quoting():
    doc = {"a": {"b-1": ["x", "no", "7447:7447", 'q"u\\o', "ü ${V:-d}", 3], "c": True,
                 "d": "on", "e": 0, "empty": {}, "list": []}, "odd key": "yes"}
    text = compose.dumps(doc, "# comment\n")
    assert compose.loads(text) == doc
    assert '"no"' in text and '"7447:7447"' in text and '"odd key": "yes"' in text
    with pytest.raises(ValueError, match="line 2"):
        compose.loads("a:\n  - item\n")
    with pytest.raises(ValueError, match="line 1: b: not a JSON value"):
        compose.loads("b: plain words\n")
    with pytest.raises(TypeError):
        compose.dumps({"a": 1.5})


def test_cmd_compose_writes_checks_and_rejects(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(ROOT)
    out = tmp_path / "c.yml"
    assert compose.main(["scenarios/base.toml", "-o", str(out), "--run-id", "r1"]) == 0
    assert "${COVTRACK_RUN_ID:-r1}" in out.read_text()
    assert compose.main(["scenarios/base.toml", "-o", str(out), "--run-id", "r1",
                         "--check"]) == 0
    assert compose.main(["scenarios/base.toml", "-o", str(out), "--check"]) == 1
    assert "out of date" in capsys.readouterr().err
    assert compose.main(["scenarios/nope.toml", "-o", str(out)]) == 2
    assert compose.main(["scenarios/base.toml", "-o", str(out), "--run-id", "a b"]) == 2
    assert "invalid run id" in capsys.readouterr().err
    assert compose.main(["scenarios/base.toml", "-o", str(tmp_path / "no" / "c.yml")]) == 2
    assert "cannot write" in capsys.readouterr().err


def _system_yaml_available() -> bool:
    return Path(SYSTEM_PYTHON).exists() and subprocess.run(
        [SYSTEM_PYTHON, "-c", "import yaml"], capture_output=True).returncode == 0


@pytest.mark.skipif(not _system_yaml_available(), reason="no PyYAML for /usr/bin/python3")
def test_a_real_yaml_parser_reads_the_same_document():
    code = "import json, sys, yaml; print(json.dumps(yaml.safe_load(sys.stdin)))"
    out = subprocess.run([SYSTEM_PYTHON, "-c", code], input=COMPOSE_FILE.read_text(),
                         capture_output=True, text=True, check=True, timeout=30)
    assert json.loads(out.stdout) == _doc()


@pytest.mark.skipif(shutil.which("docker-compose") is None, reason="docker-compose not installed")
def test_docker_compose_config_accepts_the_file():
    env = {**os.environ, "COVTRACK_RUN_ID": "lab-7"}
    out = subprocess.run(["docker-compose", "-f", str(COMPOSE_FILE), "config"], env=env,
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert "- lab-7" in out.stdout and "- tcp/router:7447" in out.stdout
    assert "${" not in out.stdout and "user: 1000:1000" in out.stdout


# -- the services as local processes --------------------------------------------------------
def _interpolate(text: str, env: dict[str, str]) -> str:
    """Compose's ``${VAR}`` / ``${VAR:-default}`` (default when unset or empty)."""
    return re.sub(r"\$\{(\w+)(?::-([^}]*))?\}",
                  lambda m: env.get(m[1]) or (m[2] or ""), text)


def _local_argv(service: dict, paths: dict[str, Path], endpoint: str, env) -> list[str]:
    argv = []
    for arg in service["command"]:
        arg = _interpolate(arg, env)
        arg = arg.replace("tcp/router:7447", endpoint).replace("tcp/0.0.0.0:7447", endpoint)
        for inside, host in paths.items():
            if arg == inside or arg.startswith(inside + "/"):
                arg = str(host) + arg[len(inside):]
        argv.append(arg)
    return [sys.executable, "-m", "covtrack", *argv]


def _mounts(services: dict, scenario: Path, runs: Path, secret: Path) -> dict[str, Path]:
    paths = {}
    for service in services.values():
        for volume in service.get("volumes", []):
            source, inside = volume.split(":")[:2]
            paths[inside] = runs if source == "./runs" else scenario
        for name in service.get("secrets", []):
            paths[f"/run/secrets/{name}"] = secret  # compose mounts a secret there
    return paths


def _stop(procs: dict[str, subprocess.Popen]) -> None:
    for p in procs.values():
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGTERM)
    for p in procs.values():
        try:
            p.wait(timeout=5)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()


def _tail(path: Path) -> str:
    return path.read_text(errors="replace")[-3000:] if path.exists() else ""


@pytest.mark.integration
def test_compose_services_as_local_processes_equal_the_centralised_run(tmp_path):
    services = _doc()["services"]
    assert {s["image"] for s in services.values()} == {  # no eclipse/zenoh
        compose.ROBOT_IMAGE, compose.SUPERVISOR_IMAGE}
    sc = load(ROOT / "scenarios/base.toml")
    sc = dataclasses.replace(sc, run=dataclasses.replace(sc.run, steps=STEPS))
    scenario = tmp_path / "base.toml"
    scenario.write_text(dump_scenario(sc))
    runs, logs = tmp_path / "runs", tmp_path / "logs"
    runs.mkdir()
    logs.mkdir()
    run_id = f"compose-test-{free_port()}"
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    secret = tmp_path / "covtrack.key"
    secret.write_text("a compose test secret, 32 chars\n")
    secret.chmod(0o600)
    paths = _mounts(services, scenario, runs, secret)
    env = {"COVTRACK_RUN_ID": run_id}
    order = [*list(services)[2:], "supervisor", "router"]  # router last: order must not matter
    procs: dict[str, subprocess.Popen] = {}
    try:
        for name in order:
            with open(logs / f"{name}.log", "wb") as log:
                procs[name] = subprocess.Popen(
                    _local_argv(services[name], paths, endpoint, env), cwd=tmp_path,
                    stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                    start_new_session=True)
        try:
            code = procs["supervisor"].wait(timeout=60)
        except subprocess.TimeoutExpired:
            pytest.fail(f"supervisor still running after 60 s:\n{_tail(logs / 'supervisor.log')}")
        assert code == 0, _tail(logs / "supervisor.log")
        for name in order[:-2]:  # every robot stops on the supervisor's Stop
            assert procs[name].wait(timeout=15) == 0, _tail(logs / f"{name}.log")
    finally:
        _stop(procs)
    run_dir = runs / run_id
    summary = json.loads((run_dir / "summary.json").read_text())
    assert (summary["outcome"], summary["mode"], summary["steps_completed"]) == (
        "completed", "distributed", STEPS)
    assert summary["access"] == "closed"
    assert "closed: 19 users, run " + run_id in (logs / "router.log").read_text()
    assert (run_dir / "recording.rrd").stat().st_size > 0
    cent = tmp_path / "cent"
    run_centralized(sc, cent, rerun="off", progress=False)
    assert compare_runs(run_dir, cent) == []


# -- Zenoh config files (TLS, user/password) ------------------------------------------------
def _pubsub(router_file: Path | None, client_file: Path | None, proto: str = "tcp") -> bool:
    """True if two clients with ``client_file`` exchange a sample through a router."""
    import zenoh

    endpoint = f"{proto}/127.0.0.1:{free_port()}"

    def with_file(cfg, path):
        return apply_zenoh_config_file(cfg, path)

    with open_session(with_file(router_config([endpoint]), router_file)):
        try:
            clients = [open_session(with_file(client_config([endpoint], timeout_ms=1500),
                                              client_file)) for _ in range(2)]
        except ConnectionError:
            return False
        try:
            got: list[bytes] = []
            sub = clients[1].declare_subscriber("ct/test", lambda s: got.append(
                s.payload.to_bytes()))
            deadline = time.monotonic() + 5
            while not got and time.monotonic() < deadline:
                clients[0].put("ct/test", b"x", congestion_control=zenoh.CongestionControl.BLOCK)
                time.sleep(0.05)
            sub.undeclare()
            return got[:1] == [b"x"]
        finally:
            for c in clients:
                c.close()


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


@pytest.mark.integration
def test_zenoh_config_file_user_password(tmp_path):
    creds = _write(tmp_path / "credentials.txt", "robot:s3cret\n")
    router = _write(tmp_path / "router.json5",
                    f'{{transport: {{auth: {{usrpwd: {{dictionary_file: "{creds}"}}}}}}}}')
    good = _write(tmp_path / "good.json5", '{transport: {auth: {usrpwd: '
                  '{user: "robot", password: "s3cret"}}}}  // JSON5 comment')
    bad = _write(tmp_path / "bad.json5",
                 '{transport: {auth: {usrpwd: {user: "robot", password: "guess"}}}}')
    assert _pubsub(router, good)
    assert not _pubsub(router, bad)
    assert not _pubsub(router, None)
    with pytest.raises(ValueError, match="not a readable Zenoh config"):
        apply_zenoh_config_file(None, _write(tmp_path / "x.json5", "{mode: 3"))


def _openssl(*args: str, cwd: Path) -> None:
    subprocess.run(["openssl", *args], cwd=cwd, check=True, capture_output=True, timeout=30)


@pytest.mark.integration
@pytest.mark.skipif(shutil.which("openssl") is None, reason="openssl not installed")
def test_zenoh_config_file_tls(tmp_path):
    ec = ("-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:P-256", "-nodes")
    _openssl("req", "-x509", *ec, "-days", "1", "-subj", "/CN=ca", "-keyout", "ca.key",
             "-out", "ca.pem", cwd=tmp_path)
    _openssl("req", *ec, "-subj", "/CN=router", "-keyout", "router.key", "-out", "router.csr",
             cwd=tmp_path)
    _write(tmp_path / "san.cnf", "subjectAltName=IP:127.0.0.1,DNS:router\n")
    _openssl("x509", "-req", "-in", "router.csr", "-CA", "ca.pem", "-CAkey", "ca.key",
             "-CAcreateserial", "-days", "1", "-extfile", "san.cnf", "-out", "router.pem",
             cwd=tmp_path)
    router = _write(tmp_path / "router.json5", '{transport: {link: {tls: {'
                    f'listen_private_key: "{tmp_path}/router.key", '
                    f'listen_certificate: "{tmp_path}/router.pem"}}}}}}}}')
    client = _write(tmp_path / "client.json5", '{transport: {link: {tls: {'
                    f'root_ca_certificate: "{tmp_path}/ca.pem"}}}}}}}}')
    assert _pubsub(router, client, "tls")
    assert not _pubsub(router, None, "tls")  # the router's certificate is not trusted
