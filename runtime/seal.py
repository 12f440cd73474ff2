"""Frame authentication: every frame and ack carries a MAC of the link it travels.

Each pair of processes ``{a, b}`` of a run shares one *link key*, ``HMAC-SHA256(master, "covtrack/
link/<run>/<user a>/<user b>")`` (users sorted, ``runtime.access.user``).  ``master`` is the run's
secret: random, made by ``covtrack run`` for that run (closed, ``--open`` and ``--zenoh-config``
runs alike), or derived from ``--secret-file``.  A process started by ``covtrack run`` gets only
the keys of its own links (a table in its credentials' pipe, ``runtime.access``), never the
master: it can check every frame sent to it and sign every frame it sends, but it holds no key
of a link between two other processes, so it cannot make a frame that one of them would take
as the other's.

On the wire a sealed frame is ``body || counter || tag``:

- ``body``: the msgpack frame or ack (``common.protocol.messages.encode``), whose round and
  sequence numbers are therefore inside the MAC;
- ``counter``: 8 bytes, big-endian, one per frame a process sends (to any peer), starting at the
  wall clock in ns when the process started, so a restarted process counts on from above;
- ``tag``: the first 16 bytes of keyed BLAKE2b (the link key) of ``"<src user>><dst user>|"``,
  the body and the counter (the direction and the run are in it: a frame cannot be turned
  around or moved to another run).

The receiver finds the sender in the frame's key expression (``topics.parse_link``) and
verifies the tag with that link's key (a frame that fails raises :class:`Rejected`, reason
``mac``); only then is the body decoded.  Once the frame is known to claim the link it came on,
its counter is checked (:meth:`Sealer.fresh`): a counter not above the last one taken from that
sender is a replay (Zenoh delivers a sender's puts to one receiver in order, and faults are
injected after this check, ``runtime.transport``).

Nothing here opens a session or reads a clock but at construction.
"""

from __future__ import annotations

import hashlib
import hmac
import secrets
import struct
import time

from covtrack.common.types import Addr

TAG_BYTES = 16
COUNTER = struct.Struct(">Q")
TRAILER_BYTES = COUNTER.size + TAG_BYTES
KEY_BYTES = 32


class Rejected(Exception):
    """A frame that fails authentication; ``reason`` is ``mac`` or ``stale``."""

    def __init__(self, reason: str, text: str) -> None:
        super().__init__(text)
        self.reason = reason


def _user(who: Addr) -> str:
    return f"{who[0]}-{who[1]}"


def new_master() -> bytes:
    """A run's secret for its frames: 256 random bits."""
    return secrets.token_bytes(KEY_BYTES)


def master_from_secret(secret: bytes) -> bytes:
    """The frames' master of a run whose processes share ``secret`` (``--secret-file``)."""
    return hmac.new(secret, b"covtrack/frames", hashlib.sha256).digest()


def link_key(master: bytes, run_id: str, a: Addr, b: Addr) -> bytes:
    """The key the link between ``a`` and ``b`` shares (either direction)."""
    first, second = sorted((_user(a), _user(b)))
    text = f"covtrack/link/{run_id}/{first}/{second}".encode()
    return hmac.new(master, text, hashlib.sha256).digest()


class LinkKeys:
    """The link keys of process ``me``: from a ``table`` (peer user -> key, handed over) or
    derived on demand from the run's ``master``."""

    def __init__(self, me: Addr, run_id: str, *, master: bytes | None = None,
                 table: dict[str, bytes] | None = None, peers: list[Addr] = ()) -> None:
        if (master is None) == (table is None):
            raise ValueError("LinkKeys: give master or table")
        if table is not None and any(len(k) != KEY_BYTES for k in table.values()):
            raise ValueError(f"LinkKeys: a link key holds {KEY_BYTES} bytes")
        self.me, self.run_id, self.peers = me, run_id, list(peers)
        self._master = master
        self._table = dict(table or {})

    def table(self) -> dict[str, bytes]:
        """The keys known now, by peer user (all of a table; those derived so far else)."""
        return dict(self._table)

    def key(self, peer: Addr) -> bytes | None:
        name = _user(peer)
        key = self._table.get(name)
        if key is None and self._master is not None:
            key = self._table[name] = link_key(self._master, self.run_id, self.me, peer)
        return key

    def table_for(self, who: Addr, peers: list[Addr]) -> dict[str, bytes]:
        """The keys of ``who``'s links to ``peers`` (needs the master)."""
        if self._master is None:
            raise ValueError("LinkKeys: a table cannot be derived from a table")
        return {_user(p): link_key(self._master, self.run_id, who, p) for p in peers
                if p != who}


class Sealer:
    """Signs the frames process ``me`` sends and verifies those it receives (``keys`` None:
    frames go out bare and are taken bare: a process started apart with no secret)."""

    def __init__(self, me: Addr, keys: LinkKeys | None) -> None:
        self.me, self.keys = me, keys
        self._tx = time.time_ns()
        self._out: dict[Addr, object] = {}  # peer -> BLAKE2b state with key and direction fed
        self._in: dict[Addr, object] = {}
        self._last: dict[Addr, int] = {}  # sender -> the last counter taken from it

    @property
    def on(self) -> bool:
        return self.keys is not None

    def _state(self, cache: dict, peer: Addr, src: Addr, dst: Addr):
        state = cache.get(peer)
        if state is None:
            key = self.keys.key(peer)
            if key is None:
                return None
            state = hashlib.blake2b(key=key, digest_size=TAG_BYTES)
            state.update(f"{_user(src)}>{_user(dst)}|".encode())
            cache[peer] = state
        return state

    def seal(self, dst: Addr, body: bytes) -> bytes:
        if self.keys is None:
            return body
        self._tx += 1
        counter = COUNTER.pack(self._tx)
        state = self._state(self._out, dst, self.me, dst)
        if state is None:
            raise ValueError(f"no link key for {_user(dst)}")
        h = state.copy()
        h.update(body)
        h.update(counter)
        return body + counter + h.digest()

    def open(self, src: Addr, wire: bytes) -> tuple[bytes, int]:
        """The body of ``wire`` from ``src`` and its counter; Rejected if its tag is wrong.
        The counter is checked by :meth:`fresh` once the frame is known to be what it claims
        (a frame rejected for another reason must not move the sender's counter on)."""
        if self.keys is None:
            return wire, 0
        state = self._state(self._in, src, src, self.me)
        if state is None or len(wire) < TRAILER_BYTES:
            raise Rejected("mac", f"no valid MAC from {_user(src)}")
        view = memoryview(wire)
        h = state.copy()
        h.update(view[:-TAG_BYTES])  # the body and the counter
        if not hmac.compare_digest(h.digest(), view[-TAG_BYTES:]):
            raise Rejected("mac", f"MAC of a frame from {_user(src)} does not verify")
        (counter,) = COUNTER.unpack_from(wire, len(wire) - TRAILER_BYTES)
        return wire[:-TRAILER_BYTES], counter

    def fresh(self, src: Addr, counter: int) -> bool:
        """Whether ``counter`` is above the last taken from ``src`` (then it is the last);
        False: a replay."""
        if self.keys is None:
            return True
        if counter <= self._last.get(src, 0):
            return False
        self._last[src] = counter
        return True
