"""Zenoh glue shared by every process shell (agent, target, supervisor).

Sessions and their configs are ``runtime.session``'s; a Bus works over one open session.

Bus. Publish / subscribe of ``common.protocol.messages`` over the keys of
``common.protocol.topics``. Publishers are RELIABLE and BLOCK, declared once per key. The process's
single loop takes every item with :meth:`Bus.get`. Liveliness tokens announce processes;
:meth:`Bus.watch_alive` turns their appearance and disappearance into :class:`Presence` items.

Receive path. The first subscription (a process's inbox) is a Zenoh FIFO channel that the loop
itself blocks on: a frame goes from Zenoh's network thread straight to the loop, with no Python
thread in between (a Python callback costs a thread hand-off and GIL contention per message:
``docs/performance.md``). Every other subscription, and liveliness, is a callback that only
decodes and appends to a local deque, then *wakes* the loop with a session-local put on the
channel's key of a random token that never leaves the process (anything else arriving there,
an empty payload included, is decoded and rejected if invalid). A timeout is such a wake too,
sent by a small alarm thread when the loop is still blocked at its deadline.

Readiness rule: declare every subscription first, then :meth:`Bus.declare_alive`. A process that
sees the token (``Presence(..., alive=True)``) can publish to it without loss. The supervisor
watches every token; a robot only the supervisor's, and publishes to a peer once the supervisor
names it (``runtime.loop``: a redone step calls :meth:`Bus.rematch`).

Imports stay light (zenoh, msgpack): the target process uses this module.
"""

import os
import threading
import time
from collections import Counter, deque
from dataclasses import dataclass

import zenoh

from covtrack.common.protocol import messages, topics
from covtrack.common.protocol.messages import DecodeError, Message
from covtrack.runtime.alarm import Alarm
from covtrack.runtime.seal import Rejected

MATCH_WAIT_S = 2.0  # longest a put waits for the session to learn of a matching subscriber
CHANNEL_CAPACITY = 4096  # frames queued for the loop; a full channel back-pressures Zenoh


@dataclass(frozen=True, slots=True)
class Presence:
    """A process's liveliness token appeared (``alive``) or vanished. Local, never on the wire."""

    kind: str
    pid: int
    alive: bool


class Bus:
    """Messages of run ``run_id`` over one open session; owned by the process's single loop.

    ``n_agents`` / ``n_targets``, when given, make decoding reject unknown ids. Call
    ``publish`` from the owning loop only. Keep the Bus referenced while the process runs:
    its subscribers and tokens are undeclared when it is garbage-collected (or closed).
    """

    def __init__(
        self,
        session: zenoh.Session,
        run_id: str,
        *,
        n_agents: int | None = None,
        n_targets: int | None = None,
    ) -> None:
        self.session = session
        self.run_id = topics.check_run_id(run_id)
        self.last_reject: str | None = None
        # (key, payload) -> the payload to decode, or Rejected (counted ``rejected.<reason>``):
        # the transport's check of a frame's MAC, before anything is decoded
        self.opener = None
        self._scope = zenoh.KeyExpr(topics.run_all(run_id))
        self._limits = {"n_agents": n_agents, "n_targets": n_targets}
        self._lock = threading.Lock()
        self._counts: Counter[str] = Counter()  # counted by Zenoh's threads, under the lock
        self._loop_counts: Counter[str] = Counter()  # counted by the owning loop alone
        self._publishers: dict[str, zenoh.Publisher] = {}
        self._entities: list = []  # subscribers and tokens, kept alive until close()
        self._channel = None  # the handler the loop blocks on (first subscription)
        self._channel_key: str | None = None
        self._local: deque[tuple[str, Message | Presence]] = deque()  # from callbacks
        self._alarm: Alarm | None = None
        self._wake_pub: zenoh.Publisher | None = None
        self._wake_lock = threading.Lock()
        self._wake_token = os.urandom(16)
        self._had_router = bool(session.info.routers_zid())  # a client's: it is connected
        self._watching = False  # liveliness watched: vanished tokens bump the epoch
        self._epoch = 0  # bumped whenever a token of the run vanishes
        self._matched: dict[str, int] = {}  # key -> the epoch its publisher last matched in

    def __enter__(self) -> "Bus":
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()

    def _in_scope(self, key_expr: str) -> str:
        try:
            inside = self._scope.includes(zenoh.KeyExpr(key_expr))
        except zenoh.ZError as exc:
            raise ValueError(f"invalid key expression {key_expr!r}: {exc}") from None
        if not inside:
            raise ValueError(f"key {key_expr!r} is outside run {self.run_id!r}")
        return key_expr

    def _count(self, name: str) -> None:
        with self._lock:
            self._counts[name] += 1

    def publish(self, key: str, msg: Message, wait: bool = True) -> None:
        """Encode ``msg`` and put it on ``key`` (reliable, blocking).

        A client's session drops a put while it knows no subscriber matching the key, and it
        learns of subscribers from the router asynchronously: a subscriber the router already
        has (its process's liveliness token was seen) can still be unknown here for a moment,
        most often for the first message to a new process.  So a put waits (up to
        ``MATCH_WAIT_S``) until the publisher matches; if nobody subscribes by then, the message
        goes out anyway and ``unmatched`` is counted.  A client that has lost its router does
        not wait: nobody can match until it is back (the put is dropped, as Zenoh drops it).
        ``wait=False`` never waits: the link layer's retransmissions and acks, which it repeats
        anyway (a retransmission to a killed process waited 2 s each time, so under loss the
        supervisor's loop starved and never saw the loss; faults.kill with faults.loss hung).

        Asking for the match costs ~20 µs (the session walks its tables), so a Bus that
        watches liveliness asks once per key until a process's token vanishes (a crash, a
        respawn, the router lost): a subscriber goes only with its process, whose token goes
        with it, so until then a key that matched still does.
        """
        self.publish_bytes(key, messages.encode(msg), msg.KIND, wait)

    def publish_bytes(self, key: str, payload: bytes, kind: str, wait: bool = True) -> None:
        """:meth:`publish` of an encoded message of ``kind`` (a sealed frame, ``runtime.seal``)."""
        epoch = self._epoch
        publisher = self._publishers.get(key) or self._declare(key)
        if wait and self._matched.get(key) != epoch:
            if publisher.matching_status.matching or self._await_match(publisher,
                                                                       self._connected):
                if self._watching:
                    self._matched[key] = epoch
            else:
                self._count("unmatched")
        publisher.put(payload)
        self._loop_counts[f"sent.{kind}"] += 1

    def _declare(self, key: str) -> zenoh.Publisher:
        publisher = self.session.declare_publisher(
            self._in_scope(key),
            congestion_control=zenoh.CongestionControl.BLOCK,
            reliability=zenoh.Reliability.RELIABLE,
            express=False,
        )
        self._publishers[key] = publisher
        return publisher

    def _connected(self) -> bool:
        """False only for a client that had a router and has none now (an outage)."""
        return not self._had_router or bool(self.session.info.routers_zid())

    @staticmethod
    def _await_match(publisher: zenoh.Publisher, connected=lambda: True) -> bool:
        deadline = time.monotonic() + MATCH_WAIT_S
        pause = 0.0005
        while time.monotonic() < deadline and connected():
            time.sleep(pause)
            if publisher.matching_status.matching:
                return True
            pause = min(2 * pause, 0.02)
        return False

    def subscribe(self, key_expr: str) -> None:
        """Deliver every valid message on ``key_expr`` to :meth:`get`; count the others.

        The first subscription becomes the loop's channel; later ones are callbacks.
        """
        key_expr = self._in_scope(key_expr)
        if self._channel is None:
            self._open_channel(key_expr)
        else:
            self._entities.append(self.session.declare_subscriber(key_expr, self._on_sample))

    def _open_channel(self, key_expr: str) -> None:
        channel = zenoh.handlers.FifoChannel(CHANNEL_CAPACITY)
        sub = self.session.declare_subscriber(key_expr, channel)
        self._entities.append(sub)
        self._channel, self._channel_key = sub.handler, key_expr
        # its own publisher: callbacks put on it while the loop may be inside a session call
        self._wake_pub = self.session.declare_publisher(
            key_expr, allowed_destination=zenoh.Locality.SESSION_LOCAL)
        self._alarm = Alarm(self._wake)

    def _ensure_channel(self) -> None:
        if self._channel is None:  # nothing subscribed yet: a private key only this Bus uses
            self._open_channel(topics.wake(self.run_id, str(self.session.zid())))

    def _wake(self) -> None:
        """Make the loop's blocking receive return (the put never leaves this session)."""
        with self._wake_lock:  # pyo3 objects: no undeclare() during a put() on another thread
            if self._wake_pub is not None:  # else closed: nobody is waiting
                self._wake_pub.put(self._wake_token)

    def _decode(self, key: str, payload: bytes, loop: bool = False) -> Message | None:
        """The message in ``payload``, counted (``loop``: by the owning loop, no lock)."""
        try:
            msg = messages.decode(payload, **self._limits)
        except DecodeError as exc:
            self.last_reject = f"{key}: {exc}"
            self._count("rejected")
            return None
        if loop:
            self._loop_counts[f"recv.{msg.KIND}"] += 1
        else:
            self._count(f"recv.{msg.KIND}")
        return msg

    def _open(self, key: str, payload: bytes, loop: bool = False) -> bytes | None:
        """``payload`` as ``opener`` lets it through, or None (counted)."""
        try:
            return self.opener(key, payload)
        except Rejected as exc:
            self.last_reject = f"{key}: {exc}"
            if loop:
                self._loop_counts[f"rejected.{exc.reason}"] += 1
            else:
                self._count(f"rejected.{exc.reason}")
            return None

    def _on_sample(self, sample: zenoh.Sample) -> None:  # Zenoh's thread: decode and enqueue
        key = str(sample.key_expr)
        payload = sample.payload.to_bytes()
        if self.opener is not None:
            payload = self._open(key, payload)
            if payload is None:
                return
        msg = self._decode(key, payload)
        if msg is not None:
            self._local.append((key, msg))
            self._wake()

    def declare_alive(self, kind: str, pid: int) -> None:
        """Announce this process as ``(kind, pid)`` until the session closes or dies."""
        token = self.session.liveliness().declare_token(topics.alive(self.run_id, kind, pid))
        self._entities.append(token)

    def watch_alive(self, kind: str | None = None) -> None:
        """Queue a Presence for every token of the run (or of its processes of ``kind``): those
        already there, then each change. A Bus that watches only some kind learns of the
        others' changes from its caller (:meth:`rematch`)."""
        self._ensure_channel()
        self._watching = True
        key = topics.alive_all(self.run_id) if kind is None else topics.alive_of(self.run_id,
                                                                                   kind)
        self._entities.append(
            self.session.liveliness().declare_subscriber(key, self._on_alive, history=True))

    def rematch(self) -> None:
        """Processes may have come and gone: ask every key's match again before its next put."""
        self._epoch += 1

    def _on_alive(self, sample: zenoh.Sample) -> None:  # Zenoh's thread: parse and enqueue
        key = str(sample.key_expr)
        try:
            kind, pid = topics.parse_alive(key)
        except ValueError as exc:
            self.last_reject = str(exc)
            self._count("rejected")
            return
        alive = sample.kind == zenoh.SampleKind.PUT
        if not alive:
            self._epoch += 1  # every match is asked again (runs in Zenoh's thread, under the GIL)
        self._local.append((key, Presence(kind, pid, alive)))
        self._wake()

    def get(self, timeout: float) -> tuple[str, Message | Presence] | None:
        """The next ``(key, message or Presence)``, or None after ``timeout`` seconds."""
        if self._channel is None:
            self._ensure_channel()
        deadline = None  # the clock is read only when nothing is waiting
        while True:
            if self._local:
                return self._local.popleft()
            sample = self._channel.try_recv()
            if sample is None:
                now = time.monotonic()
                if deadline is None:
                    deadline = now + timeout
                if now >= deadline:
                    return None
                self._alarm.arm(deadline)
                sample = self._channel.recv()  # blocks without the GIL
                self._alarm.disarm()
            item = self._take(sample)
            if item is not None:
                return item

    def _take(self, sample: zenoh.Sample) -> tuple[str, Message] | None:
        """The message of a sample from the loop's channel (None: a wake, or counted)."""
        payload = sample.payload.to_bytes()
        if payload == self._wake_token:  # look at the local items and the clock again
            return None
        key = str(sample.key_expr)
        if self.opener is not None:
            payload = self._open(key, payload, loop=True)
            if payload is None:
                return None
        msg = self._decode(key, payload, loop=True)
        return None if msg is None else (key, msg)

    def counters(self) -> dict[str, int]:
        """Snapshot: ``sent.<Kind>``, ``recv.<Kind>``, ``rejected`` (undecodable) and
        ``rejected.<reason>`` (``opener``'s)."""
        loop = dict(self._loop_counts)  # one C-level copy: atomic under the GIL
        with self._lock:
            counts = Counter(self._counts)
        counts.update(loop)
        return dict(sorted(counts.items()))

    def close(self) -> None:
        """Undeclare publishers, subscribers and tokens (closing the session does it too)."""
        if self._alarm is not None:
            self._alarm.stop()
        for entity in [*self._entities, *self._publishers.values()]:
            entity.undeclare()
        # last, once no callback can be halfway through a wake (if one hangs, the session's
        # close undeclares the publisher)
        if self._wake_lock.acquire(timeout=1.0):
            pub, self._wake_pub = self._wake_pub, None
            if pub is not None:
                pub.undeclare()
            self._wake_lock.release()
        self._entities.clear()
        self._publishers.clear()

