"""The aerial-robot process: a thin Zenoh shell around ``common.protocol.target.TargetProtocol``.

It feeds every message the link layer delivers to the protocol and sends what comes back.
Imports stay light (no numpy, scipy or networkx): zenoh, msgpack and the standard library.

A target that follows a real aerial robot (``ros2_pose``: a ROS 2 ``geometry_msgs/PoseStamped``
topic, as a motion-capture system publishes) answers each step with the newest pose received
there instead of its motion model (``runtime.ros2.bridge.PoseFollower``, docs/ros2.md); the
position of a step is taken once, so a resent or redone step gets the same one.
"""

from __future__ import annotations

import dataclasses
import sys
from dataclasses import dataclass

from covtrack.common.protocol.link import ATTEMPTS_PER_STEP
from covtrack.common.protocol.target import TargetProtocol
from covtrack.common.scenario.schema import load
from covtrack.runtime.loop import serve
from covtrack.runtime.transport import Delivery, open_transport


@dataclass(frozen=True, slots=True)
class TargetConfig:
    run_id: str
    target_id: int
    scenario: str
    parent: int | None = None
    ros2_pose: str | None = None  # follow this PoseStamped topic instead of the motion model
    ros2_range: str | None = None  # DDS discovery range (default: the scenario's ros2.range)


def _follower(cfg: TargetConfig, sc):
    """``positions(step)`` from the pose topic (each step's taken once), or None."""
    if cfg.ros2_pose is None:
        return None
    from covtrack.runtime.ros2.bridge import PoseFollower

    follow = PoseFollower(cfg.ros2_pose, cfg.ros2_range or sc.ros2.range,
                          sc.ros2.odom_timeout_s)
    taken: dict[int, tuple[float, float]] = {}

    def position(step: int) -> tuple[float, float]:
        if step not in taken:
            taken[step] = follow.position()
        return taken[step]

    return position


def main(cfg: TargetConfig, zenoh_config) -> str:
    """Run target ``cfg.target_id`` until the run stops; returns why it stopped."""
    sc = load(cfg.scenario, check_layout=False)  # the supervisor checked the layout
    try:
        proto = TargetProtocol.from_scenario(sc, cfg.target_id)
    except ValueError as exc:
        raise ValueError(f"{cfg.scenario}: {exc}") from None
    follow = _follower(cfg, sc)
    with open_transport(zenoh_config, cfg.run_id, ("target", cfg.target_id), sc) as tr:

        def handle(d: Delivery) -> None:
            outs = proto.handle(d.src, d.round, d.msg)
            if outs:
                # keep the previous step's streams: the supervisor asks for o(k+1) while step k
                # runs, and with importance functions the agents may still need o(k) resent
                tr.advance(d.round - ATTEMPTS_PER_STEP)
            for s in outs:
                msg = s.msg if follow is None else dataclasses.replace(
                    s.msg, pos=follow(s.msg.step))
                tr.send(s.round, s.dst, msg)

        why = serve(tr, handle, parent=cfg.parent)
        print(f"target {cfg.target_id}: {why}; link {tr.all_counters()}", file=sys.stderr)
        return why
