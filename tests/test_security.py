"""Closed runs against hostile clients: real processes, a real router, an attacker thread.

While a run goes on (its ``steps.jsonl`` has a record and the run has not ended), a thread in
this process attacks the run's router on loopback: sessions without or with wrong credentials,
an eavesdropper with a valid identity, and forged ``TargetPos`` frames from a valid identity,
both on another process's keys and on its own; in an ``--open`` run, an outside client that
writes forged, garbage and replayed frames on the run's keys.  The run must complete, equal the
centralised one, and count the frames it received and rejected in ``msgs_rejected`` (by reason:
``msgs_rejected_mac``, ``_key``, ``_decode``, ``_stale``).
"""

from __future__ import annotations

import socket
import threading
import time
from pathlib import Path

import pytest
import zenoh

from covtrack.common.protocol import messages as m
from covtrack.common.protocol import topics
from covtrack.common.protocol.link import round_of
from covtrack.common.scenario.schema import load
from covtrack.runtime import access
from covtrack.runtime.access import Credentials, RunAccess
from covtrack.runtime.router import free_port
from covtrack.runtime.seal import LinkKeys, Sealer, master_from_secret
from covtrack.runtime.session import client_config, open_session
from covtrack.supervisor.output.compare import compare_runs
from covtrack.supervisor.output.rundir import read_metrics
from covtrack.supervisor.run import launch
from covtrack.supervisor.run.central import run_centralized
from covtrack.supervisor.run.distributed import Timeouts
from tests.support.hooks import during_steps

pytestmark = pytest.mark.integration
STEPS = 120  # the attack starts after step 0; step 118 waits until it is over
SUP = ("supervisor", 0)


def _lines(path: Path) -> int:
    try:
        return sum(1 for line in path.read_text().splitlines() if line.strip())
    except FileNotFoundError:
        return 0


class Attack(threading.Thread):
    """Runs ``attack(endpoint, run_id)`` once the run has written its first step; records errors."""

    def __init__(self, run_dir: Path, endpoint: str, run_id: str, attack):
        super().__init__(daemon=True)
        self.run_dir, self.endpoint, self.run_id, self.attack = run_dir, endpoint, run_id, attack
        self.done, self.errors, self.during_run = threading.Event(), [], False

    def run(self) -> None:
        deadline = time.monotonic() + 120
        while _lines(self.run_dir / "steps.jsonl") < 1 and time.monotonic() < deadline:
            time.sleep(0.02)
        try:
            self.attack(self.endpoint, self.run_id)
            self.during_run = _lines(self.run_dir / "steps.jsonl") < STEPS
        except Exception as exc:  # reported by the test
            self.errors.append(exc)
        finally:
            self.done.set()


def _run_under_attack(tmp_path, monkeypatch, attack, **kw):
    port = free_port()
    monkeypatch.setattr(launch, "free_port", lambda: port)  # the run's router listens here
    sc = load("scenarios/base.toml", [f"run.steps={STEPS}"])
    run_dir, run_id = tmp_path / "dist", "sec" + str(port)
    attacker = Attack(run_dir, f"tcp/127.0.0.1:{port}", run_id, attack)

    def hold(k: int, _run) -> None:  # the last steps wait for the attack, however fast they go
        if k == STEPS - 2:
            attacker.done.wait(60)

    attacker.start()
    with during_steps(hold):
        summary = launch.run_distributed(sc, run_dir, run_id, rerun="off",
                                         progress=False, timeouts=Timeouts(step_s=30.0), **kw)
    attacker.join(timeout=60)
    assert not attacker.errors, attacker.errors
    assert attacker.done.is_set() and attacker.during_run, "the attack did not overlap the run"
    assert summary["outcome"] == "completed", summary["error"]
    assert summary["access"] == ("open" if kw.get("open_run") else "closed")
    assert summary["faults"]["lost"] == [] and summary["faults"]["redone_steps"] == 0
    run_centralized(sc, tmp_path / "central", rerun="off", progress=False)
    assert compare_runs(run_dir, tmp_path / "central") == []
    return run_dir, summary


def _session(ep: str, cred: Credentials | None, timeout_ms: int = 300):
    return open_session(access.client_auth(client_config([ep], timeout_ms=timeout_ms), cred))


def test_an_outsider_gets_no_session_while_the_run_goes_on(tmp_path, monkeypatch):
    tries = []

    def attack(ep: str, _run: str) -> None:
        host, port = ep.removeprefix("tcp/").split(":")
        for cred in (None, Credentials("agent-0", "0" * 32), Credentials("supervisor-0", "")):
            with socket.create_connection((host, int(port)), timeout=5):
                pass  # the router listens ...
            try:  # ... and admits nobody without the run's credentials
                with _session(ep, cred):
                    tries.append((cred, "admitted"))
            except ConnectionError:
                tries.append((cred, "refused"))

    _run_under_attack(tmp_path, monkeypatch, attack)
    assert [t[1] for t in tries] == ["refused"] * 3, tries


def _forged(k: int, t: int, seq: int) -> m.Frame:
    """A TargetPos of target ``t`` for step ``k``, as the target would send it (the round and
    the sequence number are predictable)."""
    return m.Frame(round_of(k, 0), "target", t, *SUP, seq, m.encode(m.TargetPos(k, t, (0.5, 0.5))))


def test_a_run_s_own_identity_cannot_forge_another_s_frames(tmp_path, monkeypatch):
    secret = tmp_path / "secret"
    secret.write_text("a-test-secret-of-32-characters!!\n")
    secret.chmod(0o600)
    sent = {"theirs": 0, "own": 0}
    eavesdropped: list[str] = []

    def attack(ep: str, run: str) -> None:
        acc = RunAccess.derive(access.read_secret(secret), run, access.processes(6, 12))
        me = ("agent", 0)
        with _session(ep, acc.credentials(("agent", 1)), 5000) as spy, \
                _session(ep, acc.credentials(me), 5000) as forger:
            spy.declare_subscriber(topics.run_all(run),
                                   lambda s: eavesdropped.append(str(s.key_expr)))
            block = zenoh.CongestionControl.BLOCK
            own = forger.declare_publisher(topics.link(run, *SUP, *me), congestion_control=block)
            # agent 0's own link key to the supervisor (it holds the secret): the MAC verifies
            sealer = Sealer(me, LinkKeys(me, run, master=master_from_secret(
                access.read_secret(secret))))
            for k in range(5, 15):
                for t in range(12):
                    for seq in (0, 1):
                        frame = m.encode(_forged(k, t, seq))
                        forger.put(topics.link(run, *SUP, "target", t), frame,
                                   congestion_control=block)  # another's key: never delivered
                        sent["theirs"] += 1
                        own.put(sealer.seal(SUP, frame))  # its own key, claiming target t
                        sent["own"] += 1

    run_dir, summary = _run_under_attack(tmp_path, monkeypatch, attack,
                                         secret_file=str(secret))
    assert sent == {"theirs": 240, "own": 240}
    rejected = sum(r["msgs_rejected"] for r in read_metrics(run_dir))
    assert 0 < rejected <= sent["own"]  # the frames that arrived: on agent 0's key, not its own
    assert summary["totals"]["msgs_rejected"] == rejected
    assert summary["totals"]["msgs_rejected_key"] == rejected  # signed, but not by the target
    assert eavesdropped == []


def _matched(session: zenoh.Session, key: str) -> zenoh.Publisher:
    """A publisher on ``key`` once the router told this session of its subscriber (a client
    drops a put it knows no subscriber for)."""
    pub = session.declare_publisher(key, congestion_control=zenoh.CongestionControl.BLOCK)
    deadline = time.monotonic() + 10
    while not pub.matching_status.matching:
        assert time.monotonic() < deadline, f"nobody subscribes to {key}"
        time.sleep(0.01)
    return pub


def test_an_outsider_cannot_write_into_an_open_run(tmp_path, monkeypatch):
    """Anybody may join an open run and read it; nothing it writes is taken.  Positions of the
    targets sent ahead of time (the attack that made every target "lost" before frames were
    authenticated), agent 0's beacons raced to agent 1, garbage on link keys and on a bare
    inbox key, and replays of frames it read: each delivered frame is dropped and counted,
    by reason, and the result equals the centralised run."""
    sent = {"mac": 0, "key": 0, "stale": 0}
    heard: list[tuple[str, bytes]] = []

    def attack(ep: str, run: str) -> None:
        with _session(ep, None, 5000) as outsider:
            spy = outsider.declare_subscriber(  # frames to the supervisor and to agent 1
                topics.run_all(run), lambda s: heard.append((str(s.key_expr),
                                                             s.payload.to_bytes())))
            deadline = time.monotonic() + 20
            while len(heard) < 300 and time.monotonic() < deadline:  # read the run first
                time.sleep(0.01)
            spy.undeclare()
            replay = [(key, data) for key, data in heard[:300]  # to the supervisor and agents
                      if "/from/" in key and "/inbox/target/" not in key]
            a0, a1 = ("agent", 0), ("agent", 1)
            targets = [_matched(outsider, topics.link(run, *SUP, "target", t)) for t in range(12)]
            beacons = _matched(outsider, topics.link(run, *a1, *a0))
            junk = _matched(outsider, topics.link(run, "agent", 2, "agent", 3))
            bare = _matched(outsider, topics.inbox(run, *SUP))
            for k in range(5, 15):
                for t in range(12):
                    for seq in (0, 1):
                        targets[t].put(m.encode(_forged(k, t, seq)))
                        sent["mac"] += 1
                for seq in range(4):
                    pos = m.encode(m.AgentPos(k, 0, (1.0, 1.0)))
                    beacons.put(m.encode(m.Frame(round_of(k, 0), *a0, *a1, seq, pos)))
                    sent["mac"] += 1
                junk.put(bytes([k]) * 40)
                sent["mac"] += 1
                bare.put(m.encode(_forged(k, 0, 0)))
                sent["key"] += 1
            pubs = {key: _matched(outsider, key) for key, _ in replay}
            for key, data in replay:
                pubs[key].put(data)
                sent["stale"] += 1

    run_dir, summary = _run_under_attack(tmp_path, monkeypatch, attack, open_run=True)
    totals = summary["totals"]
    assert sent["stale"] > 50, sent
    assert {r: totals[f"msgs_rejected_{r}"] for r in sent} == sent
    assert totals["msgs_rejected_decode"] == 0
    assert totals["msgs_rejected"] == sum(sent.values())
