"""The per-frame fast paths accept and reject exactly what the field rules say.

Frames, beacons and GHS envelopes check plain wire values inline and fall back on the general
converters for anything else; a transport keeps each peer's key and each key's parse.  Each
case below is a rule of ``common.protocol.fields`` at the edge of a fast path: a value just
outside it must still be refused, a value the converters normalise must still come out
normalised, and a cached key must not let a frame through that its own key would refuse.
"""

import math

import msgpack
import numpy as np
import pytest

from covtrack.common.protocol import messages as m
from covtrack.common.protocol import topics
from covtrack.common.protocol.messages import INT_MAX, SCHEMA_VERSION, DecodeError
from covtrack.runtime.transport import Transport

FRAME = [5, "agent", 1, "agent", 2, 0, b"payload"]  # round, src, dst, seq, payload


def _wire(kind: str, values: list) -> bytes:
    return msgpack.packb([SCHEMA_VERSION, kind, *values])


@pytest.mark.parametrize("index, value", [
    (0, INT_MAX + 1), (0, -1), (0, True), (0, 5.0),  # round
    (1, "robot"), (1, b"agent"), (3, None),  # kinds
    (2, INT_MAX + 1), (4, -3), (4, False),  # ids
    (5, -1), (5, 1.5),  # seq
    (6, "text"), (6, None),  # payload
])
def test_a_frame_just_outside_the_fast_path_is_refused(index, value):
    values = list(FRAME)
    values[index] = value
    with pytest.raises(DecodeError):
        m.decode(_wire("Frame", values))


def test_a_frame_of_an_oversized_payload_is_refused():
    big = bytes(m.MAX_PAYLOAD_BYTES + 1)
    with pytest.raises(ValueError, match="payload"):
        m.Frame(5, "agent", 1, "agent", 2, 0, big)


def test_the_fast_and_the_general_path_build_equal_frames():
    plain = m.Frame(*FRAME)
    odd = m.Frame(np.int64(5), "agent", np.int32(1), "agent", 2, np.uint8(0),
                  bytearray(b"payload"))  # numpy ints and a bytearray: the general path
    assert odd == plain
    assert [type(getattr(odd, f)) for f in ("round", "src", "seq", "payload")] == \
        [int, int, int, bytes]
    assert m.decode(m.encode(plain)) == plain


@pytest.mark.parametrize("pos", [
    [math.nan, 1.0], [1.0, math.inf], [-math.inf, 0.0], [1.0], [1.0, 2.0, 3.0], [True, 1.0],
    ["1", 2.0], None,
])
def test_a_beacon_with_a_bad_position_is_refused(pos):
    with pytest.raises(DecodeError):
        m.decode(_wire("AgentPos", [3, 4, pos]))


@pytest.mark.parametrize("step, agent", [(-1, 4), (3, INT_MAX + 1), (True, 4), (3, 4.0)])
def test_a_beacon_with_a_bad_step_or_id_is_refused(step, agent):
    with pytest.raises(DecodeError):
        m.decode(_wire("AgentPos", [step, agent, [1.0, 2.0]]))


def test_a_beacon_normalises_what_the_converters_normalise():
    from_ints = m.decode(_wire("AgentPos", [3, 4, [1, 2]]))  # ints: floats, the general path
    assert from_ints.pos == (1.0, 2.0) and all(type(v) is float for v in from_ints.pos)
    fast = m.decode(_wire("AgentPos", [3, 4, [1.5, -2.0]]))
    assert fast == m.AgentPos(3, 4, (1.5, -2.0)) and type(fast.pos) is tuple
    assert m.AgentPos(np.int64(3), 4, np.array([1.5, -2.0])) == fast
    with pytest.raises(DecodeError, match="agent id 4"):
        m.decode(_wire("AgentPos", [3, 4, [1.5, -2.0]]), n_agents=4)


@pytest.mark.parametrize("body", [
    [2, 7, INT_MAX + 1], [2, 7, math.nan], [2, 7, math.inf], [2, 7, True],
    [2, 7, [[[1]]]],  # deeper than GHS_MAX_DEPTH
    list(range(17)),  # longer than GHS_MAX_LEN
    [2, 7, "x"], [2, 7, {"a": 1}],
])
def test_a_ghs_envelope_with_a_bad_body_is_refused(body):
    with pytest.raises(DecodeError):
        m.decode(_wire("Ghs", [3, 4, 5, body]))


def test_a_ghs_body_comes_out_as_tuples_of_plain_values():
    got = m.decode(_wire("Ghs", [3, 4, 5, [2, 7, 1, [3.25, 4, 5], None, -(2**63)]]))
    assert got.body == (2, 7, 1, (3.25, 4, 5), None, -(2**63))
    assert type(got.body[3]) is tuple
    assert m.Ghs(3, 4, 5, (np.int64(2), 1, np.float64(0.5))).body == (2, 1, 0.5)
    with pytest.raises(ValueError, match="body"):
        m.Ghs(3, 4, 5, (-(2**63) - 1,))  # below the int64 range msgpack carries
    with pytest.raises(TypeError, match="body"):
        m.Ghs(3, 4, 5, (True,))  # a bool is not a GHS int


class _Wire:
    run_id = "fast"

    def __init__(self) -> None:
        self.sent: list[tuple[str, m.Message]] = []

    def subscribe(self, _key: str) -> None:
        pass

    def publish(self, key: str, msg: m.Message, wait: bool = True) -> None:
        self.sent.append((key, msg))


def test_a_transport_keeps_one_key_per_peer_and_checks_every_frame_against_its_key():
    a, b = ("agent", 1), ("agent", 2)
    tx, rx = Transport(_Wire(), a, n_agents=3), Transport(_Wire(), b, n_agents=3)
    for step in range(3):
        tx.send(0, b, m.AgentPos(step, 1, (0.5, 0.5)))
    tx.send(0, ("supervisor", 0), m.Stop(0, "x"))
    keys = [k for k, _ in tx.bus.sent]
    assert keys[:3] == [topics.link("fast", *b, *a)] * 3
    assert keys[3] == topics.link("fast", "supervisor", 0, *a)
    key, fr = tx.bus.sent[0]
    for _ in range(2):  # the second time the key's parse is the kept one
        rx._arrive(key, fr)
        rx._arrive(key, m.Frame(0, "agent", 0, *b, 0, fr.payload))  # claims agent 0
        rx._arrive(topics.inbox("fast", *b), fr)  # not a link key at all
    assert rx.counters["rejected.link"] == 4
    assert [d.msg for d in rx._ready] == [m.AgentPos(0, 1, (0.5, 0.5))]  # the copy: a duplicate
    assert rx.endpoint.counters["link.duplicates"] == 1
