"""The live mirror: every completed step of a run published on ROS 2 topics (docs/ros2.md).

``attach(rec, sc)`` creates the participant and the four writers at once (before the robots are
launched, so that a subscriber already running is matched before step 0 is written) and puts
the mirror in front of the recorder's sink: each step handed to the recording is queued for
the mirror's writer thread, which encodes the messages (``cdr``: the bytes of
``content.step_messages``, without building IDL objects) and writes them.  The step
loop only enqueues, so the cost on the step's path is one ``queue.put``; ``close`` (the end of
the run) writes what is queued and waits for the subscribers' acknowledgements (2 s at most).

QoS: the poses and the step are reliable, volatile, keep last ``DEPTH``; the markers reliable,
transient-local, keep last 1 (a viewer that starts late gets the last step's markers).
"""

from __future__ import annotations

import queue
import sys
import threading

from cyclonedds.util import duration

from covtrack.common.control.lloyd import Params
from covtrack.runtime.ros2 import msgs as M
from covtrack.runtime.ros2.dds import Node, latched, reliable
from covtrack.supervisor.ros2 import cdr
from covtrack.supervisor.ros2.content import TOPICS

DEPTH = 1000  # steps a slow subscriber may lag behind without losing one
ACK_S = 2.0


class Mirror:
    def __init__(self, sc, reach: str | None = None, node: Node | None = None):
        params = Params.from_scenario(sc)
        self.step_s, self.radius, self.area = sc.ros2.step_s, params.sensing_radius, params.area
        self.node = node or Node(reach or sc.ros2.range)
        types = (M.PoseArray, M.PoseArray, M.MarkerArray, M.Float64MultiArray)
        self.types = dict(zip(TOPICS, types, strict=True))
        qos = (reliable(DEPTH), reliable(DEPTH), latched(), reliable(DEPTH))
        self.writers = {t: self.node.writer(t, cls, q) for t, cls, q in zip(TOPICS, types, qos,
                                                                           strict=True)}
        self.queue: queue.Queue = queue.Queue()
        self.error: BaseException | None = None
        self.thread = threading.Thread(target=self._run, name="ros2-mirror", daemon=True)
        self.thread.start()

    def put(self, record: dict, row: dict) -> None:
        self.queue.put((record, row))

    def publish(self, record: dict, row: dict) -> None:
        """Write one step's four messages (the writer thread calls this)."""
        for topic, data in cdr.step_messages(record, row, self.step_s, self.radius, self.area):
            self.writers[topic].write(encoded(self.types[topic], data))

    def _run(self) -> None:
        while (item := self.queue.get()) is not None:
            if self.error is None:
                try:
                    self.publish(*item)
                except Exception as exc:  # the run goes on; close() says what happened
                    self.error = exc

    def close(self) -> None:
        self.queue.put(None)
        self.thread.join()
        for w in self.writers.values():
            w.wait_for_acks(duration(seconds=ACK_S))
        if self.error is not None:
            print(f"covtrack: warning: the ROS 2 mirror stopped: {self.error}", file=sys.stderr)


def encoded(cls, data: bytes):
    """A sample of ``cls`` whose serialisation is ``data`` (CDR bytes already encoded):
    ``DataWriter.write`` checks the sample's type, then writes what its ``serialize`` gives."""
    sample = cls.__new__(cls)
    sample.serialize = lambda **_: data
    return sample


class MirroredSink:
    """The recorder's sink with the mirror in front: ``log_step`` feeds both."""

    def __init__(self, inner, mirror: Mirror):
        self._inner, self.mirror = inner, mirror

    def log_step(self, record: dict, row: dict) -> None:
        self.mirror.put(record, row)
        self._inner.log_step(record, row)

    def close(self) -> None:
        try:
            self.mirror.close()
        finally:
            self._inner.close()

    def __getattr__(self, name: str):
        return getattr(self._inner, name)


def attach(rec, sc) -> Mirror:
    """Start the mirror of ``sc``'s run and put it in front of ``rec``'s sink."""
    mirror = Mirror(sc)
    rec.sink = MirroredSink(rec.sink, mirror)
    return mirror
