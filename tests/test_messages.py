"""Message schema: round trips, normalisation, and decode rejecting anything malformed."""

import ast
import dataclasses
import enum
import random
import subprocess
import sys
from pathlib import Path

import msgpack
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from covtrack.common.protocol import messages as m
from covtrack.common.protocol.messages import (
    INT_MAX,
    INT_MIN,
    MESSAGE_TYPES,
    SCHEMA_VERSION,
    Ack,
    AgentPos,
    DecodeError,
    Done,
    Frame,
    Ghs,
    Info,
    Rect,
    StepPrepare,
    StepStart,
    Stop,
    TargetPos,
    TargetRange,
    decode,
    encode,
)

ROOT = Path(__file__).resolve().parents[1]

DONE = Done(
    step=8,
    agent_id=2,
    pos=(0.0, 0.0),
    goal=(0.1, 0.2),
    centroid=(0.3, 0.4),
    cell=((0.0, 0.0), (1.0, 0.0), (0.0, 1.0)),
    voronoi=(0, 1),
    mst=(1,),
    boundary=True,
    counters={"sent.Ghs": 3, "recv.AgentPos": 5},
    heading=0.5,
)
EXAMPLES = [
    StepPrepare(0),
    TargetPos(3, 2, (1.5, -2.0)),
    StepStart(4, (1,), (0, 1, 2), (0,), (0, 2)),
    Rect(5, (0.0, 1.0, -1.0, 2.0)),
    AgentPos(6, 1, (0.25, 0.5)),
    Ghs(7, 0, 2, (1, 7, 0, (1.5, 0, 2), 1)),
    DONE,
    Stop(9, "all steps done"),
    TargetRange(4, (0, 2)),
    Info(4, 0, 2, True, (0.0, 1.0, -1.0, 2.0), (1, 3), ((0.5, 0.5), (1.0, -1.0))),
    Frame(3001, "agent", 2, "supervisor", 0, 17, encode(AgentPos(6, 1, (0.25, 0.5)))),
    Ack(3001, "supervisor", 0, "agent", 2, 16, (18, 20)),
]
BY_KIND = {msg.KIND: msg for msg in EXAMPLES}


def wire(msg, **changes) -> list:
    """The wire list of ``msg`` with some fields replaced by raw values."""
    values = {f.name: getattr(msg, f.name) for f in dataclasses.fields(msg)}
    values.update(changes)
    return [SCHEMA_VERSION, msg.KIND, *values.values()]


def pack(obj) -> bytes:
    return msgpack.packb(obj)


def decodes_or_rejects(data, **limits) -> None:
    """The decode contract: a valid message or DecodeError, nothing else."""
    try:
        msg = decode(data, **limits)
    except DecodeError:
        return
    assert isinstance(msg, MESSAGE_TYPES)
    assert decode(encode(msg)) == msg


# ---------------------------------------------------------------- round trips


def test_examples_cover_every_kind():
    assert {type(msg) for msg in EXAMPLES} == set(MESSAGE_TYPES)
    assert len({cls.KIND for cls in MESSAGE_TYPES}) == len(MESSAGE_TYPES)


@pytest.mark.parametrize("msg", EXAMPLES, ids=lambda msg: msg.KIND)
def test_round_trip_examples(msg):
    data = encode(msg)
    back = decode(data)
    assert back == msg and type(back) is type(msg)
    assert encode(back) == data
    assert msgpack.unpackb(data)[:2] == [SCHEMA_VERSION, msg.KIND]
    assert hash(back) == hash(msg)


def test_wire_layout_is_positional():
    data = encode(AgentPos(6, 1, (0.25, 0.5)))
    assert msgpack.unpackb(data) == [6, "AgentPos", 6, 1, [0.25, 0.5]]
    assert msgpack.unpackb(encode(Stop(2, "x"))) == [6, "Stop", 2, "x"]
    start = StepStart(4, (1,), (0, 1, 2), (0,), (0, 2))  # version 2: in_range; 5: pose last
    assert msgpack.unpackb(encode(start)) == [6, "StepStart", 4, [1], [0, 1, 2], [0], [0, 2],
                                              None]
    posed = StepStart(4, (), (0,), (), (), (1.5, -2, 0.25))
    assert msgpack.unpackb(encode(posed))[-1] == [1.5, -2.0, 0.25]
    info = Info(4, 0, 2, False, (0.0, 1.0, -1.0, 2.0), (1,), ((0.5, 0.5),))  # version 3
    assert msgpack.unpackb(encode(info)) == [6, "Info", 4, 0, 2, False, [0.0, 1.0, -1.0, 2.0],
                                             [1], [[0.5, 0.5]]]
    done = msgpack.unpackb(encode(DONE))  # version 3: rect, known_targets, heard_targets;
    assert done[-5:] == [None] * 5  # version 4: beacons_missing, beacons_stale last


def test_info_rejects_targets_that_do_not_line_up():
    with pytest.raises(ValueError, match="2 points for 1 target ids"):
        Info(4, 0, 2, False, (0.0, 1.0, 0.0, 1.0), (1,), ((0.5, 0.5), (1.0, 1.0)))
    with pytest.raises(ValueError, match="increasing"):
        Info(4, 0, 2, False, (0.0, 1.0, 0.0, 1.0), (3, 1), ((0.5, 0.5), (1.0, 1.0)))
    with pytest.raises(ValueError, match="xmin <= xmax"):
        Info(4, 0, 2, False, (1.0, 0.0, 0.0, 1.0))
    bad = wire(Info(4, 0, 2, False, (0.0, 1.0, 0.0, 1.0), (7,), ((0.5, 0.5),)))
    with pytest.raises(DecodeError, match="unknown target id 7"):
        decode(pack(bad), n_agents=3, n_targets=4)


finite = st.floats(allow_nan=False, allow_infinity=False)
points = st.tuples(finite, finite)
nat = st.integers(0, INT_MAX)
small_ids = st.lists(st.integers(0, 500), unique=True, max_size=12).map(tuple)
leaf = st.none() | st.integers(INT_MIN, INT_MAX) | finite
level3 = st.lists(leaf, max_size=16).map(tuple)
level2 = st.lists(leaf | level3, max_size=16).map(tuple)
bodies = st.lists(leaf | level2, max_size=16).map(tuple)


@st.composite
def step_starts(draw):
    live = draw(small_ids)
    boundary = draw(st.lists(st.sampled_from(live), unique=True).map(tuple)) if live else ()
    near = draw(st.lists(st.sampled_from(live), unique=True).map(tuple)) if live else ()
    return StepStart(draw(nat), boundary, live, (), near)


@st.composite
def rects(draw):
    xs, ys = sorted(draw(st.tuples(finite, finite))), sorted(draw(st.tuples(finite, finite)))
    return Rect(draw(nat), (xs[0], xs[1], ys[0], ys[1]))


dones = st.builds(
    Done,
    nat,
    nat,
    points,
    points,
    points,
    st.lists(points, max_size=40).map(tuple),
    small_ids,
    small_ids,
    st.booleans(),
    st.dictionaries(st.text(min_size=1, max_size=64), nat, max_size=8),
    st.none() | finite,
)
any_message = st.one_of(
    st.builds(StepPrepare, nat),
    st.builds(TargetPos, nat, nat, points),
    step_starts(),
    rects(),
    st.builds(AgentPos, nat, nat, points),
    st.builds(Ghs, nat, nat, nat, bodies),
    dones,
    st.builds(Stop, nat, st.text(max_size=200)),
    st.builds(Frame, nat, st.sampled_from(["agent", "target", "supervisor"]), nat,
              st.sampled_from(["agent", "target", "supervisor"]), nat, nat,
              st.binary(max_size=200)),
    st.builds(Ack, nat, st.just("agent"), nat, st.just("supervisor"), nat,
              st.integers(-1, 10**6), st.lists(nat, unique=True, max_size=32).map(tuple)),
)


@settings(max_examples=300, deadline=None)
@given(any_message)
def test_round_trip_property(msg):
    data = encode(msg)
    back = decode(data)
    assert back == msg and type(back) is type(msg)
    assert encode(back) == data


# ---------------------------------------------------------------- normalisation


class Code(enum.IntEnum):
    CONNECT = 3


def test_numpy_and_lists_normalised_to_python_tuples():
    msg = Done(
        np.int64(1),
        np.int32(2),
        np.array([1.0, 2.0]),
        [np.float32(0.5), 1],
        (0, 0),
        np.array([[0, 0], [1, 0], [1, 1]]),
        np.array([3, 1]),
        [1],
        np.bool_(False),
        {"b": np.int64(2), "a": 1},
        np.float64(0.25),
    )
    assert msg == Done(1, 2, (1.0, 2.0), (0.5, 1.0), (0.0, 0.0),
                       ((0.0, 0.0), (1.0, 0.0), (1.0, 1.0)), (3, 1), (1,), False,
                       {"a": 1, "b": 2}, 0.25)  # fmt: skip
    assert type(msg.step) is int and type(msg.goal[1]) is float and type(msg.boundary) is bool
    assert type(msg.cell) is tuple and type(msg.cell[0]) is tuple
    assert list(msg.counters) == ["a", "b"]  # sorted: the bytes are deterministic
    ghs = Ghs(0, 1, 2, [Code.CONNECT, [np.float64(1.5), None, [np.int64(4)]]])
    assert ghs.body == (3, (1.5, None, (4,)))
    assert type(ghs.body[0]) is int


def test_messages_are_frozen_and_slotted():
    with pytest.raises(dataclasses.FrozenInstanceError):
        DONE.step = 3
    assert not hasattr(DONE, "__dict__")
    assert len({StepPrepare(1), StepPrepare(1), DONE}) == 2


def test_decode_accepts_bytes_like():
    data = encode(EXAMPLES[1])
    assert decode(bytearray(data)) == decode(memoryview(data)) == EXAMPLES[1]


def test_decode_error_is_a_value_error():
    assert issubclass(DecodeError, ValueError)


# ---------------------------------------------------------------- rejections


def reject(data, match: str, **limits) -> None:
    with pytest.raises(DecodeError, match=match):
        decode(data, **limits)


@pytest.mark.parametrize(
    "data, match",
    [
        ("text", "expected bytes"),
        (None, "expected bytes"),
        (b"", "invalid msgpack"),
        (b"\xc1", "invalid msgpack"),
        (encode(EXAMPLES[0]) + b"\x00", "invalid msgpack"),  # trailing bytes
        (b"\xa2\xff\xfe", "invalid msgpack"),  # invalid UTF-8
        (pack(msgpack.ExtType(5, b"x")), "invalid msgpack"),
        (pack({1: 2}), "invalid msgpack"),
        (pack(7), "array"),
        (pack([1]), "array"),
        (pack({"v": 1}), "array"),
        (b"\xc4\x00" * 3 + bytes(m.MAX_PAYLOAD_BYTES), "payload"),
    ],
    ids=lambda v: repr(v)[:30],
)
def test_decode_rejects_malformed_envelope(data, match):
    reject(data, match)


@pytest.mark.parametrize("version", [0, 1, 2, 3, 4, 5, 7, -1, "6", 6.0, True, None, [6]])
def test_decode_rejects_wrong_version(version):
    reject(pack([version, *wire(EXAMPLES[4])[1:]]), "schema version")


@pytest.mark.parametrize("kind", ["Nope", "agentpos", "", 5, None, b"AgentPos", ["AgentPos"]])
def test_decode_rejects_unknown_kind(kind):
    reject(pack([SCHEMA_VERSION, kind, 6, 1, [0.0, 0.0]]), "unknown message kind")


@pytest.mark.parametrize("msg", EXAMPLES, ids=lambda msg: msg.KIND)
def test_decode_rejects_wrong_field_count(msg):
    reject(pack(wire(msg)[:-1]), "fields")
    reject(pack([*wire(msg), 0]), "fields")


NAN, INF = float("nan"), float("inf")
BIG = INT_MAX + 1
BAD_FIELDS = [
    # (kind, field, wire value, reason)
    ("StepPrepare", "step", -1, "outside"),
    ("StepPrepare", "step", BIG, "outside"),
    ("StepPrepare", "step", "3", "expected an int"),
    ("StepPrepare", "step", True, "expected an int"),
    ("StepPrepare", "step", 3.0, "expected an int"),
    ("StepPrepare", "step", None, "expected an int"),
    ("TargetPos", "pos", [NAN, 0.0], "not finite"),
    ("TargetPos", "pos", [0.0, INF], "not finite"),
    ("TargetPos", "pos", [0.0, -INF], "not finite"),
    ("TargetPos", "pos", [0.0], "2 coordinates"),
    ("TargetPos", "pos", [0.0, 1.0, 2.0], "items > 2"),
    ("TargetPos", "pos", {"x": 0}, "expected a sequence"),
    ("TargetPos", "pos", [0.0, "1"], "expected a float"),
    ("TargetPos", "pos", [0.0, True], "expected a float"),
    ("TargetPos", "pos", [0.0, None], "expected a float"),
    ("TargetPos", "target_id", -2, "outside"),
    ("StepStart", "live", [0, 0], "duplicate"),
    ("StepStart", "live", [0, 1.0], "expected an int"),
    ("StepStart", "live", 3, "expected a sequence"),
    ("StepStart", "live", list(range(m.MAX_IDS + 1)), "items >"),
    ("StepStart", "boundary", [5], "not live"),
    ("StepStart", "in_range", [5], "not live"),
    ("StepStart", "in_range", [1, 1], "duplicate"),
    ("StepStart", "in_range", [0, -1], "outside"),
    ("StepStart", "in_range", None, "expected a sequence"),
    ("StepStart", "pose", [0.0, 1.0], "expected \\(x, y, heading\\)"),
    ("StepStart", "pose", [0.0, 1.0, NAN], "not finite"),
    ("StepStart", "pose", [0.0, 1.0, 2.0, 3.0], "items > 3"),
    ("StepStart", "pose", "abc", "expected a sequence"),
    ("Rect", "rect", [1.0, 0.0, 0.0, 1.0], "xmin <= xmax"),
    ("Rect", "rect", [0.0, 1.0, 2.0, 1.0], "ymin <= ymax"),
    ("Rect", "rect", [0.0, 1.0, 0.0], "4 numbers"),
    ("Rect", "rect", [0.0, 1.0, 0.0, NAN], "not finite"),
    ("AgentPos", "agent_id", "1", "expected an int"),
    ("AgentPos", "pos", "ab", "expected a sequence"),
    ("AgentPos", "pos", b"ab", "expected a sequence"),
    ("Ghs", "src", None, "expected an int"),
    ("Ghs", "body", [1, [2, [3, [4]]]], "deeper"),
    ("Ghs", "body", list(range(17)), "items > 16"),
    ("Ghs", "body", [0, list(range(17))], "items > 16"),
    ("Ghs", "body", [1, "connect"], "expected an int, float, None or sequence"),
    ("Ghs", "body", [1, True], "expected an int, float, None or sequence"),
    ("Ghs", "body", [1, {"a": 1}], "expected an int, float, None or sequence"),
    ("Ghs", "body", [1, [NAN]], "not finite"),
    ("Ghs", "body", [2**64 - 1], "outside"),
    ("Ghs", "body", 5, "expected a sequence"),
    ("Done", "cell", [[0.0, 0.0]] * (m.MAX_POLYGON_VERTICES + 1), "items > 4096"),
    ("Done", "cell", [[0.0, 0.0], [1.0, INF]], r"cell\[1\].*not finite"),
    ("Done", "cell", [[0.0, 0.0], [1.0]], r"cell\[1\].*2 coordinates"),
    ("Done", "voronoi", list(range(m.MAX_IDS + 1)), "items >"),
    ("Done", "mst", [1, -1], "outside"),
    ("Done", "boundary", 1, "expected a bool"),
    ("Done", "boundary", None, "expected a bool"),
    ("Done", "counters", [["a", 1]], "expected a mapping"),
    ("Done", "counters", {"a": -1}, "outside"),
    ("Done", "counters", {"a": 1.5}, "expected an int"),
    ("Done", "counters", {"": 1}, "empty counter name"),
    ("Done", "counters", {"x" * 65: 1}, "characters > 64"),
    ("Done", "counters", {f"c{i}": 0 for i in range(257)}, "entries > 256"),
    ("Done", "counters", {b"a": 1}, "expected a str"),
    ("Done", "heading", NAN, "not finite"),
    ("Done", "heading", "north", "expected a float"),
    ("Done", "centroid", [INF, 0.0], "not finite"),
    ("Done", "goal", None, "expected a sequence"),
    ("Stop", "reason", "x" * 201, "characters > 200"),
    ("Stop", "reason", b"bytes", "expected a str"),
    ("Stop", "reason", 3, "expected a str"),
]


@pytest.mark.parametrize(
    "kind, name, value, match", BAD_FIELDS, ids=lambda v: repr(v)[:24] if v is not None else "None"
)
def test_decode_rejects_bad_field(kind, name, value, match):
    msg = BY_KIND[kind]
    reject(pack(wire(msg, **{name: value})), f"^{kind}: .*{match}")


@pytest.mark.parametrize("kind, name, value, match", BAD_FIELDS)
def test_constructor_rejects_bad_field(kind, name, value, match):
    """The same checks guard construction, so encode() cannot emit what decode() rejects."""
    msg = BY_KIND[kind]
    with pytest.raises((TypeError, ValueError), match=match):
        dataclasses.replace(msg, **{name: value})


def test_ints_accepted_for_floats():
    data = pack([SCHEMA_VERSION, "AgentPos", 0, 1, [3, -4]])
    assert decode(data).pos == (3.0, -4.0) and type(decode(data).pos[0]) is float


ID_CASES = [
    (TargetPos(0, 4, (0.0, 0.0)), "TargetPos.target_id", dict(n_targets=4)),
    (StepStart(0, (), (0, 5)), "StepStart.live", dict(n_agents=5)),
    (StepStart(0, (5,), (0, 5)), "StepStart.boundary", dict(n_agents=5)),
    (StepStart(0, (), (0, 5), (), (5,)), "StepStart.in_range", dict(n_agents=5)),
    (AgentPos(0, 9, (0.0, 0.0)), "AgentPos.agent_id", dict(n_agents=9)),
    (Ghs(0, 9, 1, ()), "Ghs.src", dict(n_agents=9)),
    (Ghs(0, 1, 9, ()), "Ghs.dst", dict(n_agents=9)),
    (dataclasses.replace(DONE, agent_id=6), "Done.agent_id", dict(n_agents=6)),
    (dataclasses.replace(DONE, voronoi=(0, 6)), "Done.voronoi", dict(n_agents=6)),
    (dataclasses.replace(DONE, mst=(6,)), "Done.mst", dict(n_agents=6)),
]


@pytest.mark.parametrize("msg, where, limits", ID_CASES, ids=lambda v: str(v)[:20])
def test_decode_rejects_unknown_ids(msg, where, limits):
    data = encode(msg)
    reject(data, f"{where}: unknown", **limits)
    bigger = {name: n + 1 for name, n in limits.items()}
    assert decode(data, **bigger) == msg
    assert decode(data) == msg  # no limits: every id is accepted


def test_id_limits_apply_to_their_own_kind_only():
    assert decode(encode(EXAMPLES[1]), n_agents=0) == EXAMPLES[1]  # a target id, n_targets=None
    assert decode(encode(EXAMPLES[4]), n_targets=0) == EXAMPLES[4]


# ---------------------------------------------------------------- fuzzing


@settings(max_examples=2500, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.binary(max_size=200))
def test_random_bytes_decode_or_reject(data):
    decodes_or_rejects(data, n_agents=10, n_targets=10)


wire_values = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-(2**63), 2**64 - 1)
    | st.floats()
    | st.text(max_size=8)
    | st.binary(max_size=8),
    lambda inner: (
        st.lists(inner, max_size=5) | st.dictionaries(st.text(max_size=4), inner, max_size=4)
    ),
    max_leaves=12,
)


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(EXAMPLES), st.data())
def test_valid_envelope_random_fields_decode_or_reject(msg, data):
    values = wire(msg)
    for i in range(2, len(values)):
        if data.draw(st.booleans()):
            values[i] = data.draw(wire_values)
    decodes_or_rejects(pack(values), n_agents=3, n_targets=3)


def random_value(rng: random.Random, depth: int = 0):
    """A random msgpack-able value, biased toward the shapes the schema expects."""
    roll = rng.randrange(12 if depth < 3 else 8)
    leaves = [
        None, rng.choice([True, False]), rng.randint(-3, 8), rng.randint(-(2**63), 2**64 - 1),
        rng.choice([0.5, -1e300, NAN, INF, -INF]), rng.choice(["", "a", "x" * 201]),
        b"\x00", rng.uniform(-10, 10),
    ]  # fmt: skip
    if roll < 8:
        return leaves[roll]
    items = [random_value(rng, depth + 1) for _ in range(rng.choice([0, 1, 2, 3, 4, 17]))]
    return items if roll < 11 else {str(i): v for i, v in enumerate(items)}


def test_valid_envelope_seeded_random_fields_decode_or_reject():
    rng = random.Random(7)
    for _ in range(3000):
        values = wire(rng.choice(EXAMPLES))
        for i in range(2, len(values)):
            if rng.random() < 0.5:
                values[i] = random_value(rng)
        decodes_or_rejects(pack(values), n_agents=3, n_targets=3)


def test_mutated_valid_messages_decode_or_reject():
    """Seeded byte flips, truncations and insertions on every kind's encoding."""
    rng = random.Random(20240601)
    for msg in EXAMPLES:
        good = encode(msg)
        for _ in range(500):
            data = bytearray(good)
            op = rng.randrange(3)
            pos = rng.randrange(len(data))
            if op == 0:
                data[pos] = rng.randrange(256)
            elif op == 1:
                del data[pos:]
            else:
                data[pos:pos] = bytes(rng.randrange(256) for _ in range(rng.randint(1, 4)))
            decodes_or_rejects(bytes(data), n_agents=3, n_targets=3)


def test_huge_declared_lengths_rejected_without_allocating():
    # array32 header claiming 2**32 - 1 items, map32 claiming as many entries, str32 likewise
    for header in (b"\xdd\xff\xff\xff\xff", b"\xdf\xff\xff\xff\xff", b"\xdb\xff\xff\xff\xff"):
        reject(header + b"\x00" * 16, "invalid msgpack")


# ---------------------------------------------------------------- purity


@pytest.mark.parametrize("module", ["common/protocol/messages.py",
                                    "common/protocol/message_kinds.py",
                                    "common/protocol/topics.py"])
def test_common_module_is_pure(module):
    tree = ast.parse((ROOT / module).read_text())
    imported = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            imported |= {alias.name.split(".")[0] for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            imported.add((node.module or "").split(".")[0])
        elif isinstance(node, ast.Call) and isinstance(node.func, ast.Name):
            assert node.func.id != "print", f"{module} prints"
    assert not imported & {"zenoh", "rerun", "time", "datetime", "numpy", "scipy", "networkx"}


def test_importing_schema_loads_no_middleware():
    code = ("import sys, covtrack.common.protocol.messages, covtrack.common.protocol.topics; "
            "print(sorted(sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT,
                         timeout=30, check=True).stdout  # fmt: skip
    loaded = set(ast.literal_eval(out))
    assert not loaded & {"zenoh", "rerun", "numpy"}
