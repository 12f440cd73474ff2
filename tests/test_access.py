"""Closed runs: per-process credentials and the router's access control (``runtime.access``).

A router runs in a thread of this process with a run's users and rules; clients open real Zenoh
sessions to it on loopback.  "Nothing arrived" is never a timed wait: after the put that must be
dropped, the same session puts a marker the receiver may get, over the same ordered path, and
the receiver's queue is read up to the marker.
"""

from __future__ import annotations

import os
import threading
from contextlib import contextmanager

import pytest

from covtrack.common.protocol import messages as m
from covtrack.common.protocol import topics
from covtrack.runtime import access, seal
from covtrack.runtime.access import Credentials, RunAccess
from covtrack.runtime.bus import Bus, Presence
from covtrack.runtime.router import free_port, run_router
from covtrack.runtime.session import client_config, open_session
from covtrack.runtime.transport import Transport
from tests.test_bus import wait_for, wait_presence, wait_presences

pytestmark = pytest.mark.integration

RUN = "closed1"
WHO = access.processes(3, 2)


@contextmanager
def closed_router(acc: RunAccess | None):
    ep = f"tcp/127.0.0.1:{free_port()}"
    stop, errors = threading.Event(), []

    def route() -> None:
        try:
            run_router([ep], stop_event=stop, access=acc)
        except Exception as exc:  # reported by the test, not lost in a thread
            errors.append(exc)

    thread = threading.Thread(target=route, daemon=True)
    thread.start()
    try:
        yield ep
    finally:
        stop.set()
        thread.join(timeout=10)
    assert not errors, errors


def client(ep: str, cred: Credentials | None, timeout_ms: int = 5000):
    return open_session(access.client_auth(client_config([ep], timeout_ms=timeout_ms), cred))


def frame(src, dst, seq: int, msg) -> m.Frame:
    return m.Frame(1, src[0], src[1], dst[0], dst[1], seq, m.encode(msg))


def test_user_names_and_the_dictionary():
    acc = RunAccess.generate(RUN, WHO)
    assert sorted(acc.passwords) == ["agent-0", "agent-1", "agent-2", "supervisor-0",
                                     "target-0", "target-1"]
    assert len(set(acc.passwords.values())) == len(WHO)
    assert all(len(p) == 32 for p in acc.passwords.values())
    lines = acc.dictionary().splitlines()
    assert lines[0] == f"agent-0:{acc.passwords['agent-0']}" and len(lines) == len(WHO)
    assert access.parse_user("target-11") == ("target", 11)
    for bad in ("agent", "agent-", "agent-01", "robot-1", "agent--1", "agent-1x"):
        with pytest.raises(ValueError, match="not a covtrack user name"):
            access.parse_user(bad)
    assert RunAccess.from_json(acc.to_json()) == acc
    assert "password" not in repr(acc.credentials(("agent", 1)))
    assert acc.passwords["agent-1"] not in repr(acc)


def test_derived_passwords_depend_on_the_secret_and_the_user_only():
    a = RunAccess.derive(b"s" * 16, "r1", WHO)
    assert a.passwords == RunAccess.derive(b"s" * 16, None, WHO).passwords
    assert a.passwords != RunAccess.derive(b"t" * 16, "r1", WHO).passwords
    assert len(set(a.passwords.values())) == len(WHO)


def test_the_rules_bind_each_user_to_its_own_keys():
    acl = RunAccess.generate(RUN, WHO).acl()
    assert acl["enabled"] and acl["default_permission"] == "deny"
    rules = {r["id"]: r for r in acl["rules"]}
    send = rules["agent-2/send"]
    assert (send["flows"], send["messages"]) == (["ingress"], ["put"])
    assert send["key_exprs"] == [f"covtrack/{RUN}/inbox/*/*/from/agent/2"]
    assert rules["agent-2/receive"]["key_exprs"] == [f"covtrack/{RUN}/inbox/agent/2/**"]
    assert rules["agent-2/token"]["key_exprs"] == [f"covtrack/{RUN}/alive/agent/2"]
    policy = next(p for p in acl["policies"] if p["subjects"] == ["agent-2"])
    assert sorted(policy["rules"]) == sorted(r for r in rules if r.startswith("agent-2/"))
    anyrun = RunAccess.generate(RUN, WHO)
    anyrun = RunAccess(None, anyrun.passwords).acl()
    assert {r["id"]: r for r in anyrun["rules"]}["target-1/send"]["key_exprs"] == \
        ["covtrack/*/inbox/*/*/from/target/1"]


def test_secret_files(tmp_path):
    path = tmp_path / "secret"
    path.write_text("  0123456789abcdef  \n")
    path.chmod(0o600)
    assert access.read_secret(path) == b"0123456789abcdef"
    path.chmod(0o640)
    with pytest.raises(ValueError, match=r"readable by other users \(mode 0640\); chmod 600"):
        access.read_secret(path)
    path.write_text("short")
    path.chmod(0o600)
    with pytest.raises(ValueError, match="at least 16 characters, found 5"):
        access.read_secret(path)
    with pytest.raises(ValueError, match="missing: No such file"):
        access.read_secret(tmp_path / "missing")


def test_credentials_cross_a_pipe_once():
    cred = Credentials("agent-4", "pw")
    fd = access.pipe_with(cred.to_json())
    assert Credentials.from_json(access.receive(fd)) == cred
    with pytest.raises(OSError):
        os.fstat(fd)  # closed after reading
    with pytest.raises(ValueError, match="--credentials-fd 9999: cannot read"):
        access.receive(9999)


def test_nobody_without_the_run_s_credentials_gets_a_session():
    acc = RunAccess.generate(RUN, WHO)
    with closed_router(acc) as ep:
        with client(ep, acc.credentials(("agent", 0))):
            pass  # the run's own user is admitted
        wrong = Credentials("agent-0", acc.passwords["agent-1"])
        for cred in (None, wrong, Credentials("intruder-0", "x" * 32)):
            with pytest.raises(ConnectionError, match="cannot open a Zenoh client session"):
                client(ep, cred, timeout_ms=500)


def test_a_process_can_put_only_as_itself_and_hears_only_its_inbox():
    acc = RunAccess.generate(RUN, WHO)
    a0, a1, a2 = ("agent", 0), ("agent", 1), ("agent", 2)
    with closed_router(acc) as ep, client(ep, acc.credentials(a0)) as s0, \
            client(ep, acc.credentials(a1)) as s1, client(ep, acc.credentials(a2)) as s2, \
            Bus(s0, RUN) as b0, Bus(s1, RUN) as b1, Bus(s2, RUN) as b2:
        b0.subscribe(topics.inbox_all(RUN, *a0))
        b2.subscribe(topics.run_all(RUN))  # an eavesdropper: it asks for everything (denied)
        b2.subscribe(topics.inbox_all(RUN, *a2))  # and for its own inbox
        b0.declare_alive(*a0)
        b2.declare_alive(*a2)
        b1.watch_alive()
        wait_presences(b1, {Presence("agent", 0, True), Presence("agent", 2, True)})
        forged = frame(("target", 1), a0, 0, m.TargetPos(0, 1, (9.0, 9.0)))
        b1.publish(topics.link(RUN, *a0, "target", 1), forged)  # another's tag: dropped
        b1.publish(topics.inbox(RUN, *a0), forged)  # no tag at all: dropped
        marker = frame(a1, a0, 0, m.AgentPos(0, 1, (1.0, 2.0)))
        b1.publish(topics.link(RUN, *a0, *a1), marker)
        key, got = wait_for(b0, lambda item: isinstance(item[1], m.Frame))
        assert (key, got) == (topics.link(RUN, *a0, *a1), marker)  # the first to arrive
        to_a2 = frame(a1, a2, 0, m.AgentPos(0, 1, (1.0, 2.0)))
        b1.publish(topics.link(RUN, *a2, *a1), to_a2)
        key, got = wait_for(b2, lambda item: isinstance(item[1], m.Frame))
        assert key == topics.link(RUN, *a2, *a1)  # not agent 0's traffic, put before it


def test_a_process_cannot_fake_another_s_presence():
    acc = RunAccess.generate(RUN, WHO)
    a0, a1 = ("agent", 0), ("agent", 1)
    with closed_router(acc) as ep, client(ep, acc.credentials(a0)) as s0, \
            Bus(s0, RUN) as watcher:
        watcher.watch_alive()
        with client(ep, acc.credentials(a1)) as s1, Bus(s1, RUN) as b1:
            b1.declare_alive("supervisor", 0)  # not its own token: the router drops it
            b1.declare_alive(*a1)
            _, first = wait_for(watcher, lambda item: isinstance(item[1], Presence))
            assert first == Presence("agent", 1, True)
        assert wait_presence(watcher, "agent", 1, False)[1] == Presence("agent", 1, False)


def test_a_frame_on_its_sender_s_key_claiming_another_sender_is_counted():
    acc = RunAccess.generate(RUN, WHO)
    sup, a0, a1 = ("supervisor", 0), ("agent", 0), ("agent", 1)
    with closed_router(acc) as ep, client(ep, acc.credentials(sup)) as s_sup, \
            client(ep, acc.credentials(a1)) as s1, Bus(s_sup, RUN) as bsup, Bus(s1, RUN) as b1:
        tr = Transport(bsup, sup)
        bsup.declare_alive(*sup)
        b1.watch_alive()
        wait_presence(b1, *sup, True)
        lie = frame(("target", 1), sup, 0, m.TargetPos(0, 1, (9.0, 9.0)))
        b1.publish(topics.link(RUN, *sup, *a1), lie)  # its own tag, another's frame
        b1.publish(topics.link(RUN, *sup, *a1), frame(a1, a0, 0, m.Stop(0, "x")))  # misrouted
        b1.publish(topics.link(RUN, *sup, *a1), frame(a1, sup, 0, m.Stop(0, "fine")))
        got = tr.get(5.0)
        assert got is not None and (got.src, got.msg) == (a1, m.Stop(0, "fine"))
        assert tr.counters["rejected.link"] == 2


def test_an_open_router_admits_anybody():
    with closed_router(None) as ep, client(ep, None) as s:
        assert str(s.zid())


# -- frames sealed with the MAC of their link (runtime.seal) ------------------------------------

def _sealers(run: str = RUN):
    adm = access.admission(run, 3, 2, local_router=True)
    return adm, {who: seal.Sealer(who, adm.credentials(who).keys) for who in WHO}


def test_a_sealed_frame_opens_at_its_receiver_only():
    adm, s = _sealers()
    a0, a1, a2 = ("agent", 0), ("agent", 1), ("agent", 2)
    wire = s[a0].seal(a1, b"body")
    body, counter = s[a1].open(a0, wire)
    assert body == b"body" and s[a1].fresh(a0, counter)
    assert not s[a1].fresh(a0, counter)  # the same frame again: a replay
    with pytest.raises(seal.Rejected) as exc:
        s[a2].open(a0, wire)  # another receiver: another link's key
    assert exc.value.reason == "mac"
    with pytest.raises(seal.Rejected):
        s[a0].open(a1, wire)  # turned around: the direction is in the MAC
    tampered = bytearray(wire)
    tampered[0] ^= 1
    with pytest.raises(seal.Rejected):
        s[a1].open(a0, bytes(tampered))
    with pytest.raises(seal.Rejected):
        s[a1].open(a0, b"body")  # no trailer: no MAC
    later = s[a0].seal(a1, b"next")
    assert s[a1].fresh(a0, s[a1].open(a0, later)[1])


def test_a_child_holds_the_keys_of_its_own_links_only():
    adm, _ = _sealers()
    a0, a1, a2 = ("agent", 0), ("agent", 1), ("agent", 2)
    cred = Credentials.from_json(adm.credentials(a0).to_json())  # as the child reads its pipe
    assert cred.password == adm.access.passwords["agent-0"]
    assert sorted(cred.keys.table()) == sorted(access.user(w) for w in WHO if w != a0)
    forger = seal.Sealer(a0, cred.keys)
    theirs = adm.credentials(a1).keys  # both ends of a link hold its key, no one else
    assert forger.keys.key(a1) == theirs.key(a0) != theirs.key(a2)
    # agent 0 holds no key of the link agent 1 -> agent 2: what it makes fails there
    victim = seal.Sealer(a2, adm.credentials(a2).keys)
    cheat = seal.Sealer(a1, cred.keys)  # agent 0's table, used as if it were agent 1's
    with pytest.raises(seal.Rejected):
        victim.open(a1, cheat.seal(a2, b"forged"))
    assert "password" not in repr(cred) and "keys" not in repr(cred)


def test_every_mode_seals_and_each_run_has_its_own_keys(tmp_path):
    one, two = access.admission(RUN, 1, 1, local_router=True, open_run=True), \
        access.admission(RUN, 1, 1, local_router=True, open_run=True)
    assert one.mode == "open" and one.access is None
    cred = one.credentials(("agent", 0))
    assert cred.password is None and cred.keys is not None
    assert one.frames.key(("agent", 0)) != two.frames.key(("agent", 0))
    secret = tmp_path / "s"
    secret.write_text("a-secret-of-at-least-16\n")
    secret.chmod(0o600)
    derived = access.admission(RUN, 1, 1, local_router=False, secret_file=str(secret))
    apart = access.frame_keys_apart(access.read_secret(secret), RUN, ("agent", 0))
    assert apart.key(("target", 0)) == derived.credentials(("agent", 0)).keys.key(("target", 0))


def test_a_process_started_apart_without_a_secret_warns(capsys):
    assert access.frame_keys_apart(None, RUN, ("agent", 3)) is None
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["covtrack: warning: agent-3 started without --secret-file: its frames carry no "
                   "MAC and it takes frames from anybody who reaches the router, in any "
                   "process's name"]
