"""The base scenario in containers: images, ``docs/deployment.md``'s compose commands, as written.

Needs a Docker engine and ``docker-compose``; run with ``make compose-test`` (marker ``docker``,
excluded from the default run). Without an engine the module skips with one line naming why.
The compose commands of the docs are run in a copy of the repository (so ``runs/run1`` is
fresh), under a compose project name of their own and with the router published on a free
port; whatever the test creates (containers, the project's network, volumes) is removed at the
end. Every docker command has a timeout.
"""

from __future__ import annotations

import itertools
import json
import os
import re
import shutil
import subprocess
import sys
import time
import warnings
from pathlib import Path

import pytest

from covtrack.runtime.router import free_port
from tests.support.split import base_scenario, steps_written

pytestmark = pytest.mark.docker

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs/deployment.md"
IMAGES = ("covtrack-robot", "covtrack-supervisor")
COPY_IGNORE = shutil.ignore_patterns(".venv", "build", "runs", ".git", "__pycache__",
                                     "*.egg-info", ".pytest_cache", ".ruff_cache", ".hypothesis")
BLOCK_TIMEOUT_S = 1200  # make images (cached) and a 60-step run in 20 containers
TEST_TIMEOUT_S = 1800  # pytest-timeout: above every block's timeout together
STEPS = 60


def _docker(*args: str, timeout: float = 60, check: bool = True) -> subprocess.CompletedProcess:
    return subprocess.run(["docker", *args], capture_output=True, text=True, timeout=timeout,
                          check=check)


def _why_no_docker() -> str | None:
    """None if a Docker engine and docker-compose are usable, else the reason."""
    if shutil.which("docker") is None:
        return "no docker command"
    try:
        info = _docker("info", "--format", "{{.ServerVersion}}", timeout=10, check=False)
    except subprocess.TimeoutExpired:
        return "docker info did not answer within 10 s"
    if info.returncode != 0:
        last = (info.stderr.strip().splitlines() or ["?"])[-1]
        return f"no Docker engine reachable ({last})"
    if shutil.which("docker-compose") is None:
        return "no docker-compose (Debian package docker-compose)"
    return None


# One line in the test report when there is no engine (a skip at collection, whatever -m says).
_NO_DOCKER = _why_no_docker()
if _NO_DOCKER:
    pytest.skip(f"docker tests skipped: {_NO_DOCKER}", allow_module_level=True)


@pytest.fixture(scope="module")
def engine() -> None:
    missing = [i for i in IMAGES if _docker("image", "inspect", i, check=False).returncode]
    if missing:
        pytest.fail(f"images {missing} missing: run `make images` (make compose-test does)")


def _modules(image: str) -> list[str]:
    code = ("import importlib.util as u; print(' '.join(m for m in ('covtrack', 'zenoh', "
            "'scipy', 'msgpack', 'rerun', 'matplotlib', 'shapely', 'networkx') "
            "if u.find_spec(m)))")
    out = _docker("run", "--rm", "--network", "none", "--entrypoint", "python", image, "-c",
                  code, timeout=120)
    return out.stdout.split()


def test_images_robot_has_the_base_install_supervisor_the_extra_both_not_root(engine):
    base = ["covtrack", "zenoh", "scipy", "msgpack"]
    assert _modules("covtrack-robot") == base
    assert _modules("covtrack-supervisor") == [*base, "rerun", "matplotlib", "shapely",
                                               "networkx"]
    for image in IMAGES:
        user = _docker("image", "inspect", "--format", "{{.Config.User}}", image).stdout
        assert user.strip() == "covtrack"
        uid = _docker("run", "--rm", "--network", "none", "--entrypoint", "id", image, "-u",
                      timeout=120).stdout
        assert uid.strip() == "1000"


def test_supervisor_image_runs_a_centralised_run_without_network(engine):
    out = _docker("run", "--rm", "--network", "none", "covtrack-supervisor", "run",
                  "scenarios/base.toml", "--centralized", "--set", "run.steps=3", "--rerun",
                  "off", "--no-progress", "--run-id", "c3", timeout=300, check=False)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "completed" in out.stdout + out.stderr


# -- docs/deployment.md, "Docker compose", as written -------------------------------------
def _compose_blocks() -> list[str]:
    """The ``sh`` blocks of the docs' "Docker compose" section, in order."""
    section = DOCS.read_text(encoding="utf-8").split("\n## Docker compose\n", 1)[1]
    section = section.split("\n## ", 1)[0]
    return re.findall(r"```sh\n(.*?)```", section, re.S)


def _labelled(kind: str, project: str) -> list[str]:
    out = _docker(kind, "ls", "-aq" if kind == "container" else "-q", "--filter",
                  f"label=com.docker.compose.project={project}", check=False)
    return out.stdout.split()


def _attached(net: str) -> list[str]:
    """The endpoints ``docker network inspect`` lists on ``net`` (container names)."""
    return _docker("network", "inspect", "--format", "{{range .Containers}}{{.Name}} {{end}}",
                   net, check=False).stdout.split()


def _remove_network(net: str, tries: int = 10) -> str:
    """Remove the network ``net``: "" once it is gone, else the engine's last word on it.

    The engine can refuse with "has active endpoints" when no container is left (moby/moby
    #43286, #42119; seen once in CI after the cut-for-good test, and for good: the two tests
    after it, which then shared the network's name, could not remove it either). Each try
    force-disconnects the endpoints the engine still lists, then retries a second later."""
    said = ""
    for _ in range(tries):
        out = _docker("network", "rm", net, timeout=60, check=False)
        if out.returncode == 0 or "not found" in out.stderr:
            return ""
        said = out.stderr.strip()
        for name in _attached(net):
            _docker("network", "disconnect", "-f", net, name, check=False)
        time.sleep(1)
    return said


def _engine_kept(net: str, said: str) -> bool:
    """True if ``net`` stays only by the engine's fault: it says "active endpoints" and lists
    none (no container, none to disconnect; only restarting the engine frees it)."""
    return "active endpoints" in said and not _attached(net)


def _clean(project: str, cwd: Path) -> list[str]:
    """Remove everything of the compose project ``project`` (containers, networks, volumes);
    what the engine said of each network it would not remove, but of one only its own fault
    keeps (:func:`_engine_kept`), which is a warning in the test report."""
    down = subprocess.run(["docker-compose", "-p", project, "down", "-v", "--remove-orphans",
                           "-t", "2"], cwd=cwd, capture_output=True, text=True, timeout=180,
                          check=False)
    ids = _labelled("container", project)
    if ids:
        _docker("container", "rm", "-f", *ids, timeout=120, check=False)
    refused = []
    for net in _labelled("network", project):
        said = _remove_network(net)
        if said and _engine_kept(net, said):  # said in the report; the next test has its own
            warnings.warn(f"the Docker engine keeps network {net} with no endpoint left "
                          f"(moby/moby#43286; restart dockerd to free it): {said}", stacklevel=1)
        elif said:
            refused.append(f"{net}: {said}")
    for volume in _labelled("volume", project):
        _docker("volume", "rm", volume, timeout=120, check=False)
    if refused:  # what docker-compose down said too, for the report
        refused.append(f"docker-compose down: {down.stderr.strip()[-1000:]}")
    return refused


_PROJECTS = itertools.count()


@pytest.fixture
def checkout(engine, tmp_path):
    """A copy of the repository and the environment the docs' commands run in."""
    repo = tmp_path / "covtrack"
    shutil.copytree(ROOT, repo, ignore=COPY_IGNORE)
    project = f"covtrack-test-{os.getpid()}-{next(_PROJECTS)}"  # one a test: a leak stays its own
    env = {**os.environ, "COMPOSE_PROJECT_NAME": project, "COVTRACK_PORT": str(free_port()),
           "PY": sys.executable, "PATH": f"{Path(sys.executable).parent}:{os.environ['PATH']}"}
    try:
        yield repo, env
    finally:
        refused = _clean(project, repo)
    assert _labelled("container", project) == [] and refused == []


def _run_block(block: str, repo: Path, env: dict) -> str:
    try:
        out = subprocess.run(["bash", "-euxo", "pipefail", "-c", block], cwd=repo, env=env,
                             capture_output=True, text=True, timeout=BLOCK_TIMEOUT_S)
    except subprocess.TimeoutExpired as exc:
        pytest.fail(f"still running after {BLOCK_TIMEOUT_S} s:\n{block}\n{exc.stderr}")
    assert out.returncode == 0, f"{block}\nexit {out.returncode}\n{out.stderr[-4000:]}"
    return out.stdout


@pytest.mark.timeout(TEST_TIMEOUT_S)
def test_docs_compose_commands_run_the_base_scenario_equal_to_the_centralised_run(checkout):
    repo, env = checkout
    blocks = _compose_blocks()
    assert any("docker-compose run --rm supervisor" in b for b in blocks)
    assert any("covtrack compare runs/run1" in b for b in blocks)
    stdout = "".join(_run_block(block, repo, env) for block in blocks)
    run = repo / "runs/run1"
    summary = json.loads((run / "summary.json").read_text())
    assert (summary["outcome"], summary["mode"], summary["steps_completed"]) == (
        "completed", "distributed", STEPS)
    for path in (run, run / "summary.json", run / "recording.rrd"):
        assert (path.stat().st_uid, path.stat().st_gid) == (os.getuid(), os.getgid()), path
    assert "summary.json" in stdout and "recording.rrd" in stdout  # ls runs/run1
    assert _labelled("container", env["COMPOSE_PROJECT_NAME"]) == []  # docker-compose down


# -- several hosts: the robots' network cut off, an agent killed ------------------------------
def _compose_ids(project: str, kind: str, **labels: str) -> list[str]:
    filters = [f"label=com.docker.compose.project={project}",
               *(f"label=com.docker.compose.{k}={v}" for k, v in labels.items())]
    args = [kind, "ls", "-q"] + (["-a"] if kind == "container" else [])
    return _docker(*args, *(a for f in filters for a in ("--filter", f))).stdout.split()


class ComposeRun:
    """``docker-compose run --rm supervisor`` of a copy of ``scenarios/base.toml`` in the
    background, as docs/deployment.md runs it, with the test's own secret and run id."""

    def __init__(self, repo: Path, env: dict, run_id: str, steps: int, **extra: str):
        base_scenario(repo / "scenarios", steps)  # written over the copy's base.toml
        (repo / "runs").mkdir(exist_ok=True)
        (repo / "secrets").mkdir(mode=0o700, exist_ok=True)
        key = repo / "secrets/covtrack.key"
        key.write_bytes(os.urandom(32).hex().encode())
        key.chmod(0o600)
        self.repo, self.run = repo, repo / "runs" / run_id
        self.project = env["COMPOSE_PROJECT_NAME"]
        self.env = {**env, "COVTRACK_RUN_ID": run_id, "COVTRACK_UID": str(os.getuid()),
                    "COVTRACK_GID": str(os.getgid()), **extra}
        self.log = repo / "supervisor.log"
        with open(self.log, "wb") as log:
            self.proc = subprocess.Popen(["docker-compose", "run", "--rm", "supervisor"],
                                         cwd=repo, env=self.env, stdout=log,
                                         stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)

    def wait_steps(self, n: int, timeout_s: float = 600) -> None:
        """Until n steps are in steps.jsonl (20 containers start one after the other)."""
        deadline = time.monotonic() + timeout_s
        while steps_written(self.run / "steps.jsonl") < n:
            assert self.proc.poll() is None, self.text()[-3000:]
            assert time.monotonic() < deadline, f"no {n} steps in {timeout_s} s"
            time.sleep(0.05)

    def finish(self, timeout_s: float = 300) -> tuple[int, dict]:
        try:
            code = self.proc.wait(timeout=timeout_s)
        finally:
            if self.proc.poll() is None:
                self.proc.kill()
                self.proc.wait(timeout=30)
        return code, json.loads((self.run / "summary.json").read_text())

    def text(self) -> str:
        return self.log.read_text(errors="replace")

    def container(self, service: str) -> str:
        (cid,) = _compose_ids(self.project, "container", service=service)
        return cid

    def robots_network(self) -> str:
        (net,) = _compose_ids(self.project, "network", network="robots")
        return net

    def central(self) -> Path:
        """The centralised run of the same scenario, on the host."""
        out = subprocess.run([sys.executable, "-m", "covtrack", "run", "scenarios/base.toml",
                              "--centralized", "--run-id", "central", "--rerun", "off",
                              "--no-progress"], cwd=self.repo, capture_output=True, text=True,
                             timeout=300)
        assert out.returncode == 0, out.stderr
        return self.repo / "runs/central"

    def equal_to_central(self) -> None:
        out = subprocess.run([sys.executable, "-m", "covtrack", "compare", str(self.run),
                              str(self.central())], capture_output=True, text=True, timeout=300)
        assert out.returncode == 0, out.stdout[-3000:]


ROBOTS = [f"agent:{i}" for i in range(6)] + [f"target:{t}" for t in range(12)]
LOST = re.compile(r"supervisor: ((?:agent|target):\d+) lost at step \d+; waiting up to")


@pytest.mark.timeout(TEST_TIMEOUT_S)
def test_robots_network_cut_for_good_the_supervisor_names_every_lost_process(checkout):
    """``docker network disconnect`` of the router from the robots' network after step 3 of a
    400-step run: the supervisor (on the other network) names each of the 18 robots it lost,
    waits ``COVTRACK_PROCESS_TIMEOUT`` (15 s) for them, then fails naming them again."""
    run = ComposeRun(*checkout, "cut1", 400, COVTRACK_PROCESS_TIMEOUT="15")
    run.wait_steps(3)
    _docker("network", "disconnect", run.robots_network(), run.container("router"))
    cut = time.monotonic()
    named: dict[str, float] = {}
    while run.proc.poll() is None and time.monotonic() < cut + 300:
        for who in LOST.findall(run.text()):
            named.setdefault(who, time.monotonic() - cut)
        time.sleep(0.1)
    code, summary = run.finish()
    # Exactly the robots whose sessions the router dropped: named on stderr, in faults.lost and
    # in the error. Zenoh's router does not always drop every dead session (docs/deployment.md).
    assert named and set(named) <= set(ROBOTS), run.text()[-3000:]
    assert sorted({e["process"] for e in summary["faults"]["lost"]}) == sorted(named)
    missing = re.search(r"waiting for processes: (.*)", summary["error"])
    assert missing, summary["error"]
    said = {f"{kind}:{i}" for kind, ids in re.findall(r"(agent|target) \[([\d, ]+)\]", missing[1])
            for i in ids.split(", ")}
    assert said == set(named), (said, named)
    times = sorted(named.values())
    print(f"lost robots named {times[0]:.1f} s (first), {times[len(times) // 2]:.1f} s (median), "
          f"{times[-1]:.1f} s (last) after the cut, then aborted {time.monotonic() - cut:.1f} s")
    assert (code, summary["outcome"]) == (1, "aborted"), run.text()[-3000:]
    assert 3 <= summary["steps_completed"] == steps_written(run.run / "steps.jsonl") < 400


@pytest.mark.timeout(TEST_TIMEOUT_S)
def test_robots_network_cut_for_5_s_the_robots_rejoin_and_the_run_equals_the_central_one(
        checkout):
    """A cut longer than the lease (1 s): the router drops robots, the supervisor waits for them
    (grace: ``--process-timeout``, 60 s); they come back by reconnecting (a robot waits 15 s for
    its supervisor) or, restarted by their policy, as new processes; the step is redone."""
    run = ComposeRun(*checkout, "cut2", 60)
    run.wait_steps(3)
    net, router = run.robots_network(), run.container("router")
    _docker("network", "disconnect", net, router)
    time.sleep(5)
    _docker("network", "connect", "--alias", "router", net, router)
    code, summary = run.finish()
    assert (code, summary["outcome"]) == (0, "completed"), run.text()[-3000:]
    lost = sorted({e["process"] for e in summary["faults"]["lost"]})
    print(f"lost and back: {lost}")
    assert lost and set(lost) <= set(ROBOTS)  # the router sees some leases expire, not all
    assert summary["faults"]["redone_steps"] >= 1
    restarts = {who: json.loads(_docker("inspect", "--format", "{{json .RestartCount}}",
                                        run.container(who.replace(":", "-"))).stdout)
                for who in ROBOTS}
    print(f"container restarts: {restarts}")  # a robot waits 15 s for its supervisor, so a
    run.equal_to_central()  # 5 s cut is survived by reconnecting, and restarts are rare


@pytest.mark.timeout(TEST_TIMEOUT_S)
def test_an_agent_container_killed_from_the_host_is_restarted_and_the_run_goes_on(checkout):
    """``kill -9`` of the PID ``docker inspect`` gives for agent-2 (its init): the restart
    policy brings the container back, the supervisor redoes the step with it, told its pose."""
    run = ComposeRun(*checkout, "kill1", 60)
    run.wait_steps(3)
    agent = run.container("agent-2")
    pid = int(_docker("inspect", "--format", "{{.State.Pid}}", agent).stdout)
    os.kill(pid, 9)
    code, summary = run.finish()
    assert (code, summary["outcome"]) == (0, "completed"), run.text()[-3000:]
    assert [e["process"] for e in summary["faults"]["lost"]] == ["agent:2"]
    assert re.search(r"supervisor: agent:2 lost at step \d+; waiting up to 60 s", run.text())
    restarts = json.loads(_docker("inspect", "--format", "{{json .RestartCount}}", agent).stdout)
    print(f"agent-2 restarts: {restarts}; its log:\n" + _docker("logs", agent).stderr[-2000:])
    assert restarts >= 1
    run.equal_to_central()
