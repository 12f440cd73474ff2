"""Closed runs against hostile clients: real processes, a real router, an attacker thread.

While a run goes on (its ``steps.jsonl`` has a record and the run has not ended), a thread in
this process attacks the run's router on loopback: sessions without or with wrong credentials,
an eavesdropper with a valid identity, and forged ``TargetPos`` frames from a valid identity,
both on another process's keys and on its own.  The run must complete, equal the centralised
one, and count the frames it received and rejected in ``msgs_rejected``.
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
    assert summary["access"] == "closed"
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
            for k in range(5, 15):
                for t in range(12):
                    for seq in (0, 1):
                        frame = m.encode(_forged(k, t, seq))
                        forger.put(topics.link(run, *SUP, "target", t), frame,
                                   congestion_control=block)  # another's key: never delivered
                        sent["theirs"] += 1
                        own.put(frame)  # its own key, claiming to be target t: rejected
                        sent["own"] += 1

    run_dir, summary = _run_under_attack(tmp_path, monkeypatch, attack,
                                         secret_file=str(secret))
    assert sent == {"theirs": 240, "own": 240}
    rejected = sum(r["msgs_rejected"] for r in read_metrics(run_dir))
    assert 0 < rejected <= sent["own"]  # the frames that arrived: on agent 0's key, not its own
    assert summary["totals"]["msgs_rejected"] == rejected
    assert eavesdropped == []
