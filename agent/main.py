"""The ground-robot process: a thin Zenoh shell around ``common.protocol.agent.AgentProtocol``.

Callbacks only enqueue (``runtime.bus``); this loop owns the protocol state, feeds it every
message the link layer delivers (``runtime.transport``) and sends what it returns.  The
process exits on ``Stop``, when the supervisor's liveliness token vanishes after having been
seen, or on SIGTERM / SIGINT (``runtime.loop.serve``).

An agent in the loop (``ros2_robot``, or the scenario's ``[ros2] robots``) drives a ROS 2 robot
instead of moving itself: before it reports ``Done`` it sends the step's motion to the robot and
reports the pose the robot's odometry gives (``runtime.ros2.bridge``, docs/ros2.md).  Only then
is Cyclone DDS imported.
"""

from __future__ import annotations

import dataclasses
import sys
from dataclasses import dataclass

from covtrack.common.control.lloyd import Params
from covtrack.common.protocol import messages as m
from covtrack.common.protocol.agent import AgentProtocol, sender_ok
from covtrack.common.scenario.schema import load
from covtrack.runtime.loop import serve
from covtrack.runtime.transport import Delivery, open_transport


@dataclass(frozen=True, slots=True)
class AgentConfig:
    run_id: str
    agent_id: int
    scenario: str  # the run's scenario.toml (every default filled in)
    start: tuple[float, float] | None = None  # respawn / resume: start here, not the scenario's
    start_heading: float = 0.0
    parent: int | None = None  # exit if this parent process dies
    ros2_robot: str | None = None  # drive this ROS 2 robot (default: the scenario's [ros2] one)
    ros2_range: str | None = None  # DDS discovery range (default: the scenario's ros2.range)


def robot_name(cfg: AgentConfig, sc) -> str | None:
    """The ROS 2 robot agent ``cfg.agent_id`` drives, if any."""
    if cfg.ros2_robot is not None:
        return cfg.ros2_robot
    return next((r.name for r in sc.ros2.robots if r.agent == cfg.agent_id), None)


def _robot(cfg: AgentConfig, sc):
    """The agent's ``RobotLink`` and the robot's yaw now (its first odometry), or None."""
    name = robot_name(cfg, sc)
    if name is None:
        return None
    from covtrack.runtime.ros2.bridge import RobotLink

    link = RobotLink(name, cfg.ros2_range or sc.ros2.range, sc.ros2.odom_timeout_s)
    link.yaw = link.pose(when="at the start")[2]
    return link


def _drive(link, proto: AgentProtocol, done: m.Done, params: Params, step_s: float) -> m.Done:
    """Move the robot as the step says; the Done of where its odometry says it ended."""
    from covtrack.runtime.ros2.commands import integrator_command, unicycle_commands

    if params.unicycle is None:
        commands = [integrator_command(done.pos, done.goal, link.yaw, step_s)]
    else:
        commands = unicycle_commands(done.pos, proto._at_start[1], done.command, params.unicycle)
    x, y, link.yaw = link.drive(commands)
    proto.pos = (x, y)
    if params.unicycle is None:
        return dataclasses.replace(done, goal=(x, y))
    proto.heading = link.yaw
    return dataclasses.replace(done, goal=(x, y), heading=link.yaw)


def main(cfg: AgentConfig, zenoh_config) -> str:
    """Run agent ``cfg.agent_id`` until the run stops; returns why it stopped."""
    sc = load(cfg.scenario, check_layout=False)  # the supervisor checked the layout
    params = Params.from_scenario(sc)
    start = cfg.start or tuple(sc.agents.positions[cfg.agent_id])
    proto = AgentProtocol(cfg.agent_id, start, params, cfg.start_heading)
    link = _robot(cfg, sc)
    with open_transport(zenoh_config, cfg.run_id, ("agent", cfg.agent_id), sc) as tr:

        def handle(d: Delivery) -> None:
            if not sender_ok(d.src, d.msg):
                proto.counters["wrong_sender"] += 1
                return
            outs = proto.handle(d.round, d.msg)
            tr.advance(proto.round)
            for s in outs:
                msg = s.msg
                if isinstance(msg, m.Done) and link is not None:
                    msg = _drive(link, proto, msg, params, sc.ros2.step_s)
                if isinstance(msg, m.Done):
                    msg = dataclasses.replace(msg, counters={**msg.counters,
                                                             **tr.all_counters()})
                tr.send(proto.round, s.dst, msg)

        why = serve(tr, handle, parent=cfg.parent)
        print(f"agent {cfg.agent_id}: {why}; {proto.status()}; counters "
              f"{dict(proto.counters)} link {tr.all_counters()}", file=sys.stderr)
        return why
