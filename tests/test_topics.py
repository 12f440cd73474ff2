"""Key expressions: layout, namespacing per run, validation."""

import itertools

import pytest
import zenoh
from hypothesis import given, settings
from hypothesis import strategies as st

from covtrack.common.protocol import topics


def specific_keys(run: str) -> dict[str, str]:
    """One concrete key per family (the keys a process actually puts on)."""
    return {
        "inbox": topics.link(run, "agent", 3, "supervisor", 0),
        "wake": topics.wake(run, "a1b2"),
        "alive": topics.alive(run, "agent", 3),
    }


def wildcard_keys(run: str) -> dict[str, str]:
    return {"alive": topics.alive_all(run), "inbox": topics.inbox_all(run, "agent", 3)}


def all_keys(run: str) -> list[str]:
    return [
        *specific_keys(run).values(),
        *wildcard_keys(run).values(),
        topics.inbox(run, "target", 0),
        topics.inbox(run, "supervisor", 0),
        topics.link(run, "target", 0, "agent", 12),
        topics.alive(run, "supervisor", 0),
        topics.run_all(run),
    ]


def test_layout_is_exact():
    assert specific_keys("r1") == {
        "inbox": "covtrack/r1/inbox/agent/3/from/supervisor/0",
        "wake": "covtrack/r1/wake/a1b2",
        "alive": "covtrack/r1/alive/agent/3",
    }
    assert wildcard_keys("r1") == {"alive": "covtrack/r1/alive/*/*",
                                   "inbox": "covtrack/r1/inbox/agent/3/**"}
    assert topics.inbox("r1", "agent", 3) == "covtrack/r1/inbox/agent/3"
    assert topics.run_all("r1") == "covtrack/r1/**"


def test_every_key_is_canonical_and_inside_its_run():
    scope = zenoh.KeyExpr(topics.run_all("run_A-1"))
    for key in all_keys("run_A-1"):
        assert str(zenoh.KeyExpr(key)) == key
        assert scope.includes(zenoh.KeyExpr(key)), key


def test_each_wildcard_matches_its_own_family_only():
    specific, wild = specific_keys("r"), wildcard_keys("r")
    for (wname, wkey), (sname, skey) in itertools.product(wild.items(), specific.items()):
        assert zenoh.KeyExpr(wkey).intersects(skey) == (wname == sname), (wkey, skey)
    for (a, ka), (b, kb) in itertools.combinations(specific.items(), 2):
        assert not zenoh.KeyExpr(ka).intersects(kb), (a, b)


def test_ids_and_kinds_get_distinct_keys():
    assert topics.inbox("r", "agent", 1) != topics.inbox("r", "agent", 10)
    assert not zenoh.KeyExpr(topics.inbox("r", "agent", 0)).intersects(
        topics.inbox("r", "target", 0)
    )
    assert not zenoh.KeyExpr(topics.alive("r", "agent", 0)).intersects(
        topics.alive("r", "supervisor", 0)
    )


def _assert_disjoint(run_a: str, run_b: str) -> None:
    for ka, kb in itertools.product(all_keys(run_a), all_keys(run_b)):
        assert not zenoh.KeyExpr(ka).intersects(kb), (ka, kb)


@pytest.mark.parametrize("pair", [("a", "ab"), ("a", "a-b"), ("1", "10"), ("_", "-"), ("A", "a")])
def test_two_runs_never_overlap_tricky_pairs(pair):
    _assert_disjoint(*pair)


run_ids = st.from_regex(r"[A-Za-z0-9_-]{1,16}", fullmatch=True)


@settings(max_examples=60, deadline=None)
@given(run_ids, run_ids)
def test_two_runs_never_overlap(run_a, run_b):
    if run_a != run_b:
        _assert_disjoint(run_a, run_b)


BAD_RUNS = ["", "a/b", "*", "**", "$*", "a b", "a?b", "a#b", "é", "run\n", "a/", None, 3, b"r"]


@pytest.mark.parametrize("run", BAD_RUNS, ids=repr)
@pytest.mark.parametrize(
    "make",
    [
        topics.alive_all,
        topics.run_all,
        lambda run: topics.inbox(run, "agent", 0),
        lambda run: topics.inbox_all(run, "agent", 0),
        lambda run: topics.link(run, "agent", 0, "agent", 1),
        lambda run: topics.acl_keys(run or "", "agent", 0),  # None means every run
        lambda run: topics.wake(run, "abc"),
        lambda run: topics.alive(run, "agent", 0),
    ],
)
def test_bad_run_id_rejected(make, run):
    with pytest.raises(ValueError, match="run id"):
        make(run)


@pytest.mark.parametrize("kind", ["robot", "", "Agent", "*", "agent/1", None])
def test_bad_kind_rejected(kind):
    with pytest.raises(ValueError, match="kind"):
        topics.inbox("r", kind, 0)
    with pytest.raises(ValueError, match="kind"):
        topics.alive("r", kind, 0)


@pytest.mark.parametrize("pid", [-1, True, 1.0, "3", None])
def test_bad_id_rejected(pid):
    with pytest.raises(ValueError, match="id"):
        topics.inbox("r", "agent", pid)
    with pytest.raises(ValueError, match="id"):
        topics.alive("r", "agent", pid)


@pytest.mark.parametrize("token", ["", "a/b", "*", "a-b", None, 3])
def test_bad_wake_token_rejected(token):
    with pytest.raises(ValueError, match="wake token"):
        topics.wake("r", token)


@pytest.mark.parametrize("kind", topics.PROCESS_KINDS)
@pytest.mark.parametrize("pid", [0, 7, 123456])
def test_parse_alive_inverts_alive(kind, pid):
    assert topics.parse_alive(topics.alive("run-9", kind, pid)) == (kind, pid)


@pytest.mark.parametrize(
    "key",
    [
        topics.inbox("r", "agent", 1),
        topics.alive_all("r"),
        "covtrack/r/alive/agent/01",
        "covtrack/r/alive/agent/-1",
        "covtrack/r/alive/robot/1",
        "other/r/alive/agent/1",
        "covtrack/r/alive/agent/1/x",
        "covtrack/r$/alive/agent/1",
        None,
    ],
)
def test_parse_alive_rejects_other_keys(key):
    with pytest.raises(ValueError, match="liveliness key"):
        topics.parse_alive(key)


@pytest.mark.parametrize("dst, src", [(("agent", 0), ("agent", 1)), (("supervisor", 0),
                                      ("target", 11)), (("target", 123456), ("supervisor", 0))])
def test_parse_link_inverts_link(dst, src):
    key = topics.link("run-9", *dst, *src)
    assert topics.parse_link(key) == (dst, src)
    assert zenoh.KeyExpr(topics.inbox_all("run-9", *dst)).includes(zenoh.KeyExpr(key))
    assert not zenoh.KeyExpr(topics.inbox_all("run-9", *src)).intersects(key)


@pytest.mark.parametrize(
    "key",
    [
        topics.inbox("r", "agent", 1),  # untagged
        topics.inbox_all("r", "agent", 1),
        "covtrack/r/inbox/agent/1/from/agent/01",
        "covtrack/r/inbox/agent/1/by/agent/2",
        "covtrack/r/inbox/agent/1/from/robot/2",
        "covtrack/r/inbox/agent/-1/from/agent/2",
        "covtrack/r/inbox/agent/1/from/agent/2/x",
        "covtrack/r/alive/agent/1/from/agent/2",
        "covtrack/r$/inbox/agent/1/from/agent/2",
        None,
    ],
)
def test_parse_link_rejects_other_keys(key):
    with pytest.raises(ValueError, match="link key"):
        topics.parse_link(key)


def test_acl_keys_cover_exactly_what_a_process_does():
    keys = topics.acl_keys("r", "agent", 3)
    send, inbox = zenoh.KeyExpr(keys["send"]), zenoh.KeyExpr(keys["inbox"])
    assert send.includes(zenoh.KeyExpr(topics.link("r", "target", 0, "agent", 3)))
    assert not send.intersects(topics.link("r", "target", 0, "agent", 4))
    assert not send.intersects(topics.inbox("r", "target", 0))  # an untagged key
    assert not send.intersects(topics.link("q", "target", 0, "agent", 3))  # another run
    assert inbox.includes(zenoh.KeyExpr(topics.link("r", "agent", 3, "supervisor", 0)))
    assert not inbox.intersects(topics.link("r", "agent", 4, "agent", 3))
    assert keys["alive"] == topics.alive("r", "agent", 3)
    everywhere = topics.acl_keys(None, "agent", 3)
    assert zenoh.KeyExpr(everywhere["send"]).includes(
        zenoh.KeyExpr(topics.link("q", "target", 0, "agent", 3)))
