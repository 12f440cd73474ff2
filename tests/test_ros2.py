"""ROS 2 on the wire, checked with plain Cyclone DDS peers (``tests/support/ros2_peers.py``,
their own IDL types) on loopback: the mirror against ``positions.csv`` and ``steps.jsonl``, robots
in the loop against the centralised run, a target following a PoseStamped, and the bag read
back with mcap + mcap-ros2-support.  No ROS 2 installation is used."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
from numpy.testing import assert_allclose

from covtrack.runtime.ros2.config import localhost_xml
from covtrack.supervisor.output.compare import compare_runs
from covtrack.supervisor.output.readers import read_positions
from covtrack.supervisor.output.rundir import read_steps

pytest.importorskip("cyclonedds")
ROOT = Path(__file__).resolve().parents[1]
PY = [sys.executable, "-m"]
BASE = ROOT / "scenarios" / "base.toml"
STARTS = [(-9.0, -2.5), (-9.0, 0.0), (-9.0, 2.5), (-6.5, -2.5), (-6.5, 0.0), (-6.5, 2.5)]


def env() -> dict:
    return {**os.environ, "CYCLONEDDS_URI": localhost_xml(), "ROS_DOMAIN_ID": "0"}


class Peers:
    """Peer processes in their own folders; stopped (DIR/stop, then by pid) at the end."""

    def __init__(self, root: Path):
        self.root, self.procs = root, []

    def start(self, name: str, *args) -> Path:
        folder = self.root / name
        folder.mkdir(parents=True)
        self.procs.append((folder, subprocess.Popen(
            [*PY, "tests.support.ros2_peers", args[0], str(folder), *map(str, args[1:])],
            cwd=ROOT, env=env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)))
        deadline = time.monotonic() + 30
        while not (folder / "ready").exists():
            assert time.monotonic() < deadline, f"peer {name} not ready in 30 s"
            time.sleep(0.05)
        return folder

    def stop(self) -> None:
        for folder, _ in self.procs:
            (folder / "stop").write_text("stop")
        for _, p in self.procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


@pytest.fixture
def peers(tmp_path):
    p = Peers(tmp_path / "peers")
    yield p
    p.stop()


def covtrack(*args, timeout=240) -> subprocess.CompletedProcess:
    return subprocess.run([*PY, "covtrack", *map(str, args), "--no-progress", "--rerun", "off"],
                          cwd=ROOT, env=env(), capture_output=True, text=True, timeout=timeout)


def lines(path: Path) -> list:
    return [json.loads(line) for line in path.read_text().splitlines()]


def positions(run: Path, kind: str) -> dict[int, list[tuple[float, float]]]:
    out: dict[int, list] = {}
    for r in read_positions(run):
        if r["kind"] == kind:
            out.setdefault(r["step"], []).append((r["x"], r["y"]))
    return out


def settle(path: Path, count: int, timeout_s: float = 10.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if path.exists() and len(path.read_text().splitlines()) >= count:
            return
        time.sleep(0.05)


def test_mirror_publishes_every_step_as_positions_csv_and_the_tree(peers, tmp_path):
    sub = peers.start("sub", "sub")
    res = covtrack("run", BASE, "--ros2", "--set", "run.steps=12", "--set", "ros2.step_s=0.5",
                   "--out", tmp_path, "--run-id", "m")
    assert res.returncode == 0, res.stderr
    run = tmp_path / "m"
    for topic in ("agents", "targets", "markers", "step"):
        settle(sub / f"covtrack_{topic}.jsonl", 12)
    for kind, topic in (("agent", "agents"), ("target", "targets")):
        got = lines(sub / f"covtrack_{topic}.jsonl")
        want = positions(run, kind)
        assert len(got) == 12, f"{topic}: {len(got)} messages for 12 steps (step 0 included)"
        for k, msg in enumerate(got):
            assert msg["frame"] == "map" and msg["stamp"] == [k // 2, (k % 2) * 500_000_000]
            assert_allclose([p[:2] for p in msg["poses"]], want[k], rtol=0, atol=1e-9)
    records = read_steps(run)
    for k, markers in enumerate(lines(sub / "covtrack_markers.jsonl")):
        assert markers[0]["action"] == 3  # DELETEALL, then this step's markers
        tree = [m for m in markers if m["ns"] == "tree"][0]
        where = {a["id"]: a["pos"] for a in records[k]["agents"]}
        want = [where[i] for edge in records[k]["mst_edges"] for i in edge]
        assert tree["type"] == 5 and len(tree["points"]) == 2 * len(records[k]["mst_edges"])
        assert_allclose(tree["points"], want, rtol=0, atol=1e-9)
        cells = sorted(m["id"] for m in markers if m["ns"] == "cells")
        assert cells == sorted(a["id"] for a in records[k]["agents"] if len(a["cell"]) >= 3)
    steps = lines(sub / "covtrack_step.jsonl")
    assert [s["data"][0] for s in steps] == list(range(12))
    assert steps[0]["label"].split(",")[:3] == ["step", "time_s", "cost_H"]


def test_export_mcap_reads_back_one_message_per_topic_and_step(tmp_path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    res = covtrack("run", BASE, "--centralized", "--set", "run.steps=7", "--out", tmp_path,
                   "--run-id", "c")
    assert res.returncode == 0, res.stderr
    run = tmp_path / "c"
    res = covtrack_plain("export", run, "--mcap")
    assert res.returncode == 0 and res.stdout.strip() == f"wrote {run / 'run.mcap'}"
    seen: dict[str, list] = {}
    with open(run / "run.mcap", "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            seen.setdefault(channel.topic, []).append((schema, channel, message, decoded))
    assert {t: len(v) for t, v in seen.items()} == {
        "/covtrack/agents": 7, "/covtrack/targets": 7, "/covtrack/markers": 7,
        "/covtrack/step": 7}
    schema = seen["/covtrack/markers"][0][0]
    assert (schema.name, schema.encoding) == ("visualization_msgs/msg/MarkerArray", "ros2msg")
    for kind, topic in (("agent", "/covtrack/agents"), ("target", "/covtrack/targets")):
        want = positions(run, kind)
        for k, (_, channel, message, decoded) in enumerate(seen[topic]):
            assert channel.message_encoding == "cdr" and message.log_time == k * 10**9
            assert decoded.header.stamp.sec == k and decoded.header.frame_id == "map"
            got = [(p.position.x, p.position.y) for p in decoded.poses]
            assert_allclose(got, want[k], rtol=0, atol=1e-9)
    from covtrack.api import export, open_run

    first = (run / "run.mcap").read_bytes()
    assert export(open_run(run)) == run / "run.mcap"  # the API twin writes the same bag
    assert (run / "run.mcap").read_bytes() == first


def covtrack_plain(*args) -> subprocess.CompletedProcess:
    return subprocess.run([*PY, "covtrack", *map(str, args)], cwd=ROOT, env=env(),
                          capture_output=True, text=True, timeout=120)


ROBOTS = "ros2.robots=[" + ", ".join(f'{{agent = {i}, name = "r{i}"}}' for i in range(6)) + "]"


EXPERIMENT = ROOT / "scenarios" / "experiment.toml"
UNICYCLE_STARTS = [(-0.3, -0.6), (0.0, -0.6), (0.3, -0.6), (-0.3, -0.3), (0.0, -0.3), (0.3, -0.3)]


@pytest.mark.slow
@pytest.mark.parametrize("scenario, starts, model, steps", [
    (BASE, STARTS, "integrator", 15), (EXPERIMENT, UNICYCLE_STARTS, "unicycle", 6)],
    ids=["integrator", "unicycle"])
def test_every_agent_in_the_loop_equals_the_centralised_run(peers, tmp_path, scenario, starts,
                                                            model, steps):
    for i, (x, y) in enumerate(starts):
        peers.start(f"r{i}", "robot", f"r{i}", x, y, 0.01, model, 0.1)
    common = ["--set", f"run.steps={steps}", "--out", tmp_path]
    res = covtrack("run", scenario, "--set", ROBOTS, "--set", "ros2.step_s=0.01", *common,
                   "--run-id", "loop")
    assert res.returncode == 0, res.stderr
    assert covtrack("run", scenario, "--centralized", *common, "--run-id", "ref").returncode == 0
    assert compare_runs(tmp_path / "loop", tmp_path / "ref", 1e-9) == []
    moved = [c for i in range(6) for c in lines(peers.root / f"r{i}" / f"r{i}.jsonl")
             if c[:3] != [0.0, 0.0, 0.0]]
    assert len(moved) >= steps, "the robots were driven"


@pytest.mark.slow
def test_withheld_odometry_fails_the_agent_naming_the_topic(peers, tmp_path):
    peers.start("r0", "robot", "r0", -9.0, -2.5, 0.01, "integrator", 0.1, "silent")
    res = covtrack("run", BASE, "--set", 'ros2.robots=[{agent = 0, name = "r0"}]', "--set",
                   "ros2.odom_timeout_s=1.0", "--set", "run.steps=5", "--out", tmp_path,
                   "--run-id", "mute")
    assert res.returncode == 1
    summary = json.loads((tmp_path / "mute" / "summary.json").read_text())
    assert summary["outcome"] == "aborted"
    assert "agent-0 exited" in summary["error"]
    assert "no nav_msgs/msg/Odometry on /r0/odom within 1 s" in summary["error"]


@pytest.mark.slow
def test_target_follows_a_posestamped_step_by_step(peers, tmp_path, monkeypatch):
    """Target 0 of a distributed run is started with --ros2-pose (the launcher's command line
    of that one child gets the flag); the publisher moves it 0.01 m every 20 ms."""
    from covtrack.api import simulate
    from covtrack.supervisor.run import launch

    pose = peers.start("pose", "pose", "/mocap/cf0/pose", -3.0, -2.0, 0.01, 0.02)
    original = launch.child_argv

    def with_pose(kind, run_id, pid, *rest, **kw):
        argv = original(kind, run_id, pid, *rest, **kw)
        return [*argv, "--ros2-pose", "/mocap/cf0/pose"] if (kind, pid) == ("target", 0) \
            else argv

    monkeypatch.setattr(launch, "child_argv", with_pose)
    monkeypatch.setenv("CYCLONEDDS_URI", localhost_xml())
    run = simulate(BASE, {"run.steps": 20}, mode="distributed", out=tmp_path,
                   run_id="follow").path
    published = {round(x, 9) for _, x, _ in lines(pose / "poses.jsonl")}
    xs = [p[0][0] for _, p in sorted(positions(run, "target").items())]
    assert all(round(x, 9) in published for x in xs), "each step's o_0 is a published pose"
    assert xs == sorted(xs) and len(set(xs)) >= 10, "it follows the moving pose, step by step"
    assert_allclose(positions(run, "target")[5][1], (0.5, -2.0), atol=1e-12)  # model motion


@pytest.mark.slow
def test_centralized_run_is_mirrored_too(peers, tmp_path):
    sub = peers.start("sub", "sub")
    res = covtrack("run", BASE, "--centralized", "--ros2", "--set", "run.steps=6", "--out",
                   tmp_path, "--run-id", "cm")
    assert res.returncode == 0, res.stderr
    settle(sub / "covtrack_agents.jsonl", 6)
    got = lines(sub / "covtrack_agents.jsonl")
    want = positions(tmp_path / "cm", "agent")
    assert len(got) == 6
    for k, m in enumerate(got):
        assert_allclose([p[:2] for p in m["poses"]], want[k], rtol=0, atol=1e-9)
