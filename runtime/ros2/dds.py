"""A Cyclone DDS participant that speaks ROS 2: topic names ``rt/<name>``, ROS 2's QoS.

QoS (docs/ros2.md, "Topics"): ``RELIABLE`` is ROS 2's default profile with a deeper history
(reliable, volatile, keep last ``depth``); ``LATCHED`` is reliable, transient-local, keep last 1
(a late subscriber gets the last sample, as a latched ROS 2 topic).
"""

from __future__ import annotations

from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

from covtrack.runtime.ros2.config import configure, domain_id


def reliable(depth: int = 10) -> Qos:
    return Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.Durability.Volatile,
               Policy.History.KeepLast(depth))


def latched() -> Qos:
    return Qos(Policy.Reliability.Reliable(duration(seconds=1)),
               Policy.Durability.TransientLocal, Policy.History.KeepLast(1))


class Node:
    """One participant on ``ROS_DOMAIN_ID``, configured for ``reach`` (``config.configure``)."""

    def __init__(self, reach: str = "localhost"):
        configure(reach)
        self.participant = DomainParticipant(domain_id())
        self._topics: dict[str, Topic] = {}

    def _topic(self, name: str, cls) -> Topic:
        if name not in self._topics:
            self._topics[name] = Topic(self.participant, "rt" + name, cls)
        return self._topics[name]

    def writer(self, name: str, cls, qos: Qos) -> DataWriter:
        """A writer of ROS 2 topic ``name`` (absolute, e.g. ``/covtrack/agents``)."""
        return DataWriter(self.participant, self._topic(name, cls), qos=qos)

    def reader(self, name: str, cls, qos: Qos) -> DataReader:
        return DataReader(self.participant, self._topic(name, cls), qos=qos)
