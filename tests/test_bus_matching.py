"""A put right after a subscriber appears must not be lost (found in CI: a beacon dropped).

A Zenoh client drops a put while its session knows no matching subscriber, and it learns of
new subscribers from the router asynchronously; ``Bus.publish`` waits for the match.  Without
that wait this test lost 2 of 40 messages on the reference machine.
"""

from __future__ import annotations

import subprocess
import sys
import time

import pytest

from covtrack.common.protocol import messages as m
from covtrack.common.protocol import topics
from covtrack.runtime.bus import Bus, Presence
from covtrack.runtime.router import free_port
from covtrack.runtime.session import client_config, open_session

pytestmark = pytest.mark.integration


def test_a_put_right_after_a_new_subscriber_is_delivered():
    ep = f"tcp/127.0.0.1:{free_port()}"
    router = subprocess.Popen([sys.executable, "-m", "covtrack", "router", "-l", ep],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        cfg = client_config([ep])
        with open_session(cfg) as a, open_session(cfg) as b:
            sender, receiver = Bus(a, "match"), Bus(b, "match")
            lost = []
            for i in range(60):
                key = topics.inbox("match", "agent", i)
                receiver.subscribe(key)
                sender.publish(key, m.StepPrepare(i))  # no pause between the two
                got = receiver.get(timeout=3.0)
                if got is None or got[1] != m.StepPrepare(i):
                    lost.append(i)
            assert lost == []
            assert sender.counters().get("unmatched", 0) == 0
    finally:
        router.terminate()
        router.wait(timeout=10)


def _presence(bus: Bus, alive: bool) -> None:
    """Take items from ``bus`` until a Presence of that state (bounded)."""
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline:
        got = bus.get(timeout=0.5)
        if got is not None and isinstance(got[1], Presence) and got[1].alive == alive:
            return
    raise AssertionError(f"no Presence(alive={alive}) within 10 s")


def test_a_key_that_matched_is_asked_again_once_a_process_vanishes():
    """The match is asked once per key (it costs ~20 µs) until a token of the run vanishes:
    then the next put to a key whose subscriber went with its process waits and counts
    ``unmatched`` instead of trusting the old match."""
    ep = f"tcp/127.0.0.1:{free_port()}"
    router = subprocess.Popen([sys.executable, "-m", "covtrack", "router", "-l", ep],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        cfg = client_config([ep])
        key = topics.inbox("match", "agent", 7)
        with open_session(cfg) as a:
            sender = Bus(a, "match")
            sender.watch_alive()
            with open_session(cfg) as b:
                receiver = Bus(b, "match")
                receiver.subscribe(key)
                receiver.declare_alive("agent", 7)
                _presence(sender, True)
                for i in range(3):
                    sender.publish(key, m.StepPrepare(i))
                    assert receiver.get(timeout=3.0)[1] == m.StepPrepare(i)
                assert sender.counters().get("unmatched", 0) == 0
                receiver.close()
            _presence(sender, False)
            sender.publish(key, m.StepPrepare(9))  # nobody subscribes: waits, then counts
            assert sender.counters().get("unmatched", 0) == 1
    finally:
        router.terminate()
        router.wait(timeout=10)
