"""The link layer on Zenoh: every process sends and receives through one ``Transport``.

A message to a process is ``encode``d into a ``Frame`` of ``common.protocol.link.Endpoint``
(sequence number, acks, retransmission) and published to that process's inbox key; every frame
arriving in this process's inbox first goes through the ``Injector`` (seeded loss, latency,
duplication, reordering of the directed link it came over), then through the endpoint, which
delivers payloads in FIFO order exactly once.  Payloads are decoded and validated on delivery; a
bad one is dropped and counted (``rejected.payload``), never fatal.

Every frame is put on the key of its link (``topics.link``: receiver and sender), and a frame
whose key does not name the sender and receiver it claims is dropped and counted
(``rejected.link``): in a closed run the router lets a process put only on keys tagged with
its own name (``runtime.access``), so a frame cannot claim another process as its sender.
With link keys (``runtime.seal``, every run ``covtrack run`` starts) every frame is sealed
with the MAC of its link, and an arriving one is verified before it is decoded: a key that
names no link to this process is ``rejected.link``, a MAC that does not verify ``rejected.mac``,
a replay ``rejected.stale`` (once the frame is known to claim its own link; ``all_counters``
adds the bus's counts and the transport's up).

``get`` returns ``Delivery`` items (round, sender, message) or ``Presence`` changes, and keeps
the link layer's timers (retransmissions, delayed acks, delayed frames) running while it waits.
"""

from __future__ import annotations

import time
from collections import Counter, deque
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

from covtrack.common.protocol import messages, topics
from covtrack.common.protocol.link import Addr, Endpoint, FaultModel, Injector, model_from_spec
from covtrack.common.protocol.messages import PROTOCOL_TYPES
from covtrack.common.types import SUPERVISOR
from covtrack.runtime import access
from covtrack.runtime.bus import Bus, Presence
from covtrack.runtime.seal import LinkKeys, Rejected, Sealer
from covtrack.runtime.session import open_session
from covtrack.runtime.trace import tracer

TAG_CACHE = 4096  # link keys whose parse a Transport keeps (more peers than a run can have)


@dataclass(frozen=True, slots=True)
class Delivery:
    round: int
    src: Addr
    msg: messages.Message


class Transport:
    def __init__(self, bus: Bus, me: Addr, model: FaultModel | None = None, *,
                 n_agents: int | None = None, n_targets: int | None = None, clock=time.monotonic,
                 keys: LinkKeys | None = None):
        self.bus, self.me, self.clock = bus, me, clock
        self.sealer = Sealer(me, keys)
        self._counter = 0  # of the frame the bus's opener let through last (it is decoded next)
        if self.sealer.on:
            if getattr(bus, "_channel", None) is not None:  # the inbox would be a callback's
                raise ValueError("a Transport with link keys needs a Bus with no subscription "
                                 "yet: its inbox is the loop's channel")
            bus.opener = self._open
        self.model = model or FaultModel()
        # a fault somewhere: delayed frames, acks and retransmissions, so timers to run
        self.timers = not self.model.none
        # a round trip of the slowest link, plus the receiver's ack delay and some slack
        ack_delay = 0.005
        rto = 2.0 * self.model.max_delay_s() + 2 * ack_delay + 0.01
        self.endpoint = Endpoint(me, rto_s=rto, max_rto_s=max(0.5, 8 * rto),
                                 ack_delay_s=ack_delay, arq=self.timers)
        self.injector = Injector(me, self.model)
        self.limits = {"n_agents": n_agents, "n_targets": n_targets}
        self.counters: Counter[str] = Counter()
        self._ready: deque[Delivery | Presence] = deque()
        self.trace = tracer(me)
        self._keys: dict[Addr, str] = {}  # peer -> the key of the link to it
        self._tags: dict[str, tuple] = {}  # key -> its (dst, src), or (None, None): not a link
        bus.subscribe(topics.inbox_all(bus.run_id, me[0], me[1]))

    def send(self, rnd: int, dst: Addr, msg: messages.Message) -> None:
        fr = self.endpoint.send(rnd, dst, messages.encode(msg), self.clock())
        self.counters[f"sent.{msg.KIND}"] += 1
        if self.trace:
            self.trace.add("S", rnd, msg.KIND, dst)
        self._publish(fr)

    def _publish(self, fr, wait: bool = True) -> None:
        dst = (fr.dst_kind, fr.dst)
        key = self._keys.get(dst)
        if key is None:  # one key per peer, made once
            key = self._keys[dst] = topics.link(self.bus.run_id, *dst, *self.me)
        if self.sealer.on:
            self.bus.publish_bytes(key, self.sealer.seal(dst, messages.encode(fr)), fr.KIND, wait)
        else:
            self.bus.publish(key, fr, wait)

    def _tag(self, key: str) -> tuple:
        """The (dst, src) a link key names, or (None, None)."""
        tag = self._tags.get(key)
        if tag is None:  # parsed once per key (a key per sender), up to TAG_CACHE keys
            try:
                tag = topics.parse_link(key)
            except ValueError:
                tag = (None, None)
            if len(self._tags) < TAG_CACHE:
                self._tags[key] = tag
        return tag

    def _open(self, key: str, payload: bytes) -> bytes:
        """The bus's ``opener``: the frame's body once its MAC and counter verify."""
        dst, src = self._tag(key)
        if dst != self.me:
            raise Rejected("link", "the key names no link to this process")
        body, self._counter = self.sealer.open(src, payload)  # for _arrive, next
        return body

    def _tagged(self, key: str, fr: messages.Frame | messages.Ack) -> bool:
        """Whether the key ``fr`` came on names the link it claims (else it is counted)."""
        dst, src = self._tag(key)
        if dst == self.me == (fr.dst_kind, fr.dst) and src == (fr.src_kind, fr.src):
            return True
        self.counters["rejected.link"] += 1
        return False

    def advance(self, rnd: int) -> None:
        self.endpoint.advance(rnd)

    def _service(self, now: float) -> None:
        for fr in self.injector.due(now):
            for rnd, src, payload in self.endpoint.receive(fr, now):
                self._deliver(rnd, src, payload)
        for fr in self.endpoint.poll(now):
            self._publish(fr, wait=False)

    def _deliver(self, rnd: int, src: Addr, payload: bytes) -> None:
        try:
            msg = messages.decode(payload, **self.limits)
        except messages.DecodeError:
            self.counters["rejected.payload"] += 1
            return
        if not isinstance(msg, PROTOCOL_TYPES):
            self.counters["rejected.payload"] += 1
            return
        self.counters[f"recv.{msg.KIND}"] += 1
        if self.trace:
            self.trace.add("R", rnd, msg.KIND, src)
        self._ready.append(Delivery(rnd, src, msg))

    def _wait_s(self, now: float, deadline: float) -> float:
        times = [deadline]
        for t in (self.injector.next_time(), self.endpoint.next_time()):
            if t is not None:
                times.append(t)
        return max(0.0, min(times) - now)

    def get(self, timeout: float) -> Delivery | Presence | None:
        """The next delivered message or presence change, or None after ``timeout`` s."""
        deadline = self.clock() + timeout
        timers = self.timers
        while True:
            now = self.clock()
            if timers:
                self._service(now)
            if self._ready:
                return self._ready.popleft()
            if now >= deadline:
                return None
            wait = self._wait_s(now, deadline) if timers else deadline - now
            item = self.bus.get(timeout=wait)
            if item is None:
                continue
            key, msg = item
            if isinstance(msg, Presence):
                return msg
            self._arrive(key, msg)

    def _arrive(self, key: str, msg: messages.Message) -> None:
        """A message came on ``key``: a frame or ack of its link goes on, the rest is counted."""
        if not isinstance(msg, messages.Frame | messages.Ack):
            self.counters["rejected.kind"] += 1
        elif not self._tagged(key, msg):
            return  # counted
        elif not self.sealer.fresh((msg.src_kind, msg.src), self._counter):
            self.counters["rejected.stale"] += 1  # a replay
        elif self.timers:
            self.injector.arrive(msg, self.clock())
        else:
            for rnd, src, payload in self.endpoint.receive(msg, self.clock()):
                self._deliver(rnd, src, payload)

    def all_counters(self) -> dict[str, int]:
        out = Counter(self.counters)
        out.update(self.endpoint.counters)
        out.update(self.injector.counters)
        for name, count in self.bus.counters().items():
            if name == "rejected" or name.startswith("rejected."):
                out[name] += count
        return dict(out)


@contextmanager
def open_transport(zenoh_config, run_id: str, me: Addr, sc, *,
                   keys: LinkKeys | None | str = "noted") -> Iterator[Transport]:
    """The session, bus and transport of process ``me`` of a run of scenario ``sc``.

    ``keys``: the link keys of ``me`` (``runtime.seal``; None: unauthenticated frames); by
    default those its command line noted (``access.frame_keys``).

    Readiness rule (``runtime.bus``): the inbox is subscribed before the liveliness token is
    declared, so whoever sees the token can send to this process.
    """
    limits = {"n_agents": sc.n_agents, "n_targets": sc.n_targets}
    with open_session(zenoh_config) as session, Bus(session, run_id, **limits) as bus:
        keys = access.frame_keys(me) if keys == "noted" else keys
        tr = Transport(bus, me, model_from_spec(sc.faults), **limits, keys=keys)
        bus.watch_alive(None if me[0] == SUPERVISOR[0] else SUPERVISOR[0])  # robots: loop.serve
        bus.declare_alive(*me)
        try:
            yield tr
        finally:
            if tr.trace:
                tr.trace.flush()
