"""ROS 2 without DDS traffic: the discovery configuration covtrack writes, the name rules, the
robot commands against the motion models, the [ros2] table on the command line, the bag read
back with mcap + mcap-ros2-support, and what is refused before anything starts."""

from __future__ import annotations

import importlib.util
import math
import random
import xml.etree.ElementTree as ET

import pytest

from covtrack.common.control.motion import Unicycle, drive_unicycle
from covtrack.common.scenario.ros2_names import absolute, name_problem, robot_topics
from covtrack.runtime.ros2 import Ros2Unavailable, config, require
from covtrack.runtime.ros2.commands import integrate, integrator_command, unicycle_commands
from covtrack.supervisor.cli import main

NS = {"c": "https://cdds.io/config"}


def test_localhost_config_is_loopback_only_without_multicast():
    root = ET.fromstring(config.localhost_xml())
    domain = root.find("c:Domain", NS)
    assert domain.get("Id") == "any"
    interfaces = domain.findall("c:General/c:Interfaces/c:NetworkInterface", NS)
    assert [(i.get("address"), i.get("multicast")) for i in interfaces] == [("127.0.0.1",
                                                                            "false")]
    assert domain.find("c:General/c:AllowMulticast", NS).text == "false"
    assert [p.get("Address") for p in domain.findall("c:Discovery/c:Peers/c:Peer", NS)] == [
        "127.0.0.1"]
    assert domain.find("c:Discovery/c:ParticipantIndex", NS).text == "auto"
    assert domain.find("c:Discovery/c:MaxAutoParticipantIndex", NS).text == "119"


def test_configure_sets_localhost_and_leaves_the_users_own_and_subnet_alone():
    env: dict[str, str] = {}
    assert config.configure("localhost", env) == config.localhost_xml() == env[config.ENV]
    own = {config.ENV: "file:///etc/my-dds.xml"}
    assert config.configure("localhost", own) is None
    assert own == {config.ENV: "file:///etc/my-dds.xml"}
    empty: dict[str, str] = {}
    assert config.configure("subnet", empty) is None and empty == {}
    with pytest.raises(ValueError, match="--ros2-range: must be localhost or subnet"):
        config.configure("wan", {})


@pytest.mark.parametrize("text, value", [("", 0), ("7", 7), ("232", 232)])
def test_domain_id(text, value):
    assert config.domain_id({"ROS_DOMAIN_ID": text}) == value


@pytest.mark.parametrize("text", ["233", "-1", "x"])
def test_bad_domain_id_is_named(text):
    with pytest.raises(ValueError, match=f"ROS_DOMAIN_ID: .*got '{text}'"):
        config.domain_id({"ROS_DOMAIN_ID": text})


@pytest.mark.parametrize("name, rule", [
    ("", "must not be empty"), ("tb3/", "must not end with '/'"), ("a//b", "'//'"),
    ("3tb", "must not start with a digit"), ("a/3b", "must not start with a digit"),
    ("tb__3", "must not contain '__'"), ("tb-3", "only letters, digits and '_'"),
    ("~/odom", "resolved by a ROS 2 node"), ("{ns}/x", "resolved by a ROS 2 node")])
def test_names_ros2_rejects_are_refused_with_the_rule(name, rule):
    assert rule in name_problem(name)
    with pytest.raises(ValueError, match="--ros2-robot: .* is not a valid ROS 2 name"):
        absolute(name, "--ros2-robot")


def test_good_names_become_absolute_topics():
    assert robot_topics("tb3_0", "x") == ("/tb3_0/cmd_vel", "/tb3_0/odom")
    assert robot_topics("/team_a/tb3", "x") == ("/team_a/tb3/cmd_vel", "/team_a/tb3/odom")
    assert absolute("vrpn/cf1/pose", "x") == "/vrpn/cf1/pose"


def test_unicycle_commands_integrate_to_the_controllers_pose_bit_for_bit():
    rng = random.Random(3)
    u = Unicycle()
    for _ in range(200):
        p, h = (rng.uniform(-2, 2), rng.uniform(-2, 2)), rng.uniform(-math.pi, math.pi)
        goal = (rng.uniform(-2, 2), rng.uniform(-2, 2))
        commands = unicycle_commands(p, h, goal, u)
        assert all(c[1] == 0.0 and c[3] == u.dt_s for c in commands)
        assert integrate(p, h, commands) == drive_unicycle(p, h, goal, u)


@pytest.mark.parametrize("yaw", [0.0, 0.7, -2.5])
def test_integrator_command_reaches_the_goal_in_step_s(yaw):
    p, goal = (1.25, -3.5), (1.9, -2.75)
    vx, vy, wz, hold = integrator_command(p, goal, yaw, 0.25)
    assert (wz, hold) == (0.0, 0.25)
    reached, heading = integrate(p, yaw, [(vx, vy, wz, hold)])
    assert reached == pytest.approx(goal, abs=1e-12) and heading == pytest.approx(yaw)


def test_require_names_the_extra(monkeypatch):
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name: None if name == "cyclonedds" else real(name))
    with pytest.raises(Ros2Unavailable) as exc:
        require("--ros2")
    assert str(exc.value) == ("--ros2: needs cyclonedds, not installed: "
                              "pip install 'covtrack[ros2]'")


def test_ros2_without_the_extra_fails_before_anything_starts(monkeypatch, tmp_path, capsys):
    monkeypatch.setattr(importlib.util, "find_spec", lambda name: None)
    code = main(["run", "base", "--ros2", "--out", str(tmp_path)])
    assert code == 2 and list(tmp_path.iterdir()) == []
    assert "covtrack[ros2]" in capsys.readouterr().err


def test_robots_with_centralized_are_refused(tmp_path, capsys):
    code = main(["run", "base", "--centralized", "--out", str(tmp_path), "--set",
                 'ros2.robots=[{agent = 0, name = "tb3_0"}]'])
    err = capsys.readouterr().err
    assert code == 2 and "ros2.robots: robots in the loop need the distributed run" in err
    assert list(tmp_path.iterdir()) == []


def test_ros2_range_alone_is_refused(tmp_path, capsys):
    assert main(["run", "base", "--ros2-range", "subnet", "--out", str(tmp_path)]) == 2
    assert "--ros2-range: only with --ros2" in capsys.readouterr().err


@pytest.mark.parametrize("kind, flag, value", [("agent", "--ros2-robot", "tb-3"),
                                               ("target", "--ros2-pose", "/mocap//cf1")])
def test_robot_process_refuses_a_bad_name(kind, flag, value, capsys):
    code = main([kind, "--run-id", "r", "--id", "0", "--scenario", "scenarios/base.toml",
                 f"{flag}={value}"])
    assert code == 2
    assert f"{flag}: {value!r} is not a valid ROS 2 name" in capsys.readouterr().err


@pytest.mark.parametrize("name", ["base", "importance", "experiment"])
def test_the_mirrors_cdr_equals_cyclonedds_serialising_the_idl_messages(name):
    """The mirror writes ``cdr.step_messages``; they must be the bytes cyclonedds-python gives
    for the IDL messages of ``content`` (rectangle or fixed area; headings of unicycles)."""
    pytest.importorskip("cyclonedds")
    from covtrack.common.centralized import initial_state, simulate_step
    from covtrack.common.control.lloyd import Params
    from covtrack.common.scenario.schema import load
    from covtrack.supervisor.output.recorder import metrics_for
    from covtrack.supervisor.ros2 import cdr, content

    sc = load(f"scenarios/{name}.toml")
    params, state = Params.from_scenario(sc), initial_state(sc)
    for _ in range(3):
        record, state = simulate_step(sc, params, state)
        row = metrics_for(params, record)
        args = (record, row, 0.3, params.sensing_radius, params.area)
        idl = [(t, m.serialize()) for t, m in content.step_messages(*args)]
        assert cdr.step_messages(*args) == idl


def test_a_failing_mirror_warns_at_the_end_and_the_run_goes_on(monkeypatch, capsys):
    """The writer thread keeps the first error; the sink goes on feeding the recording, and
    close() says in one line that the mirror stopped."""
    pytest.importorskip("cyclonedds")
    from covtrack.common.scenario.schema import load
    from covtrack.supervisor.ros2 import mirror as mirror_module

    monkeypatch.setenv("CYCLONEDDS_URI", config.localhost_xml())

    def broken(*args):
        raise OSError("disk on fire")

    monkeypatch.setattr(mirror_module.cdr, "step_messages", broken)
    logged = []

    class Inner:
        def log_step(self, record, row):
            logged.append(record["step"])

        def close(self):
            logged.append("closed")

    sink = mirror_module.MirroredSink(Inner(), mirror_module.Mirror(load("scenarios/base.toml")))
    for k in range(3):
        sink.log_step({"step": k}, {})
    sink.close()
    assert logged == [0, 1, 2, "closed"]
    assert capsys.readouterr().err == ("covtrack: warning: the ROS 2 mirror stopped: "
                                       "disk on fire\n")


@pytest.mark.parametrize("item, says", [
    ('ros2.robots=[{agent = 6, name = "a"}]',
     "ros2.robots[0].agent: no such agent: the scenario has 6 (ids 0 to 5), got 6"),
    ('ros2.robots=[{agent = 0, name = "2a"}]',
     "ros2.robots[0].name: '2a' is not a valid ROS 2 name: token '2a': a token must not start "
     "with a digit"),
    ('ros2.robots=[{agent = 0, name = "a"}, {agent = 1, name = "/a"}]',
     "ros2.robots[1]: agent 1 or robot '/a' is named twice"),
    ('ros2.range="wan"', "ros2.range: must be localhost or subnet, got 'wan'"),
    ("ros2.step_s=0", "ros2.step_s: must be > 0, got 0.0"),
    ("ros2.odom_timeout_s=-1", "ros2.odom_timeout_s: must be > 0, got -1.0")])
def test_bad_ros2_table_is_one_line_naming_the_key(item, says):
    from covtrack.common.scenario.schema import ScenarioError, load

    with pytest.raises(ScenarioError) as exc:
        load("scenarios/base.toml", [item])
    assert str(exc.value) == f"scenarios/base.toml: {says}"


def test_a_ros2_table_round_trips_through_scenario_toml():
    import tomllib

    from covtrack.common.scenario.schema import dumps, from_dict, load

    sc = load("scenarios/base.toml", ['ros2.robots=[{agent = 2, name = "tb3_2"}]',
                                      "ros2.step_s=0.5"])
    assert "[ros2]" in dumps(sc)
    assert from_dict(tomllib.loads(dumps(sc)), sc.source) == sc
    assert "ros2" not in dumps(load("scenarios/base.toml"))  # the defaults: no table written
