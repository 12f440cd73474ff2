"""A put right after a subscriber appears must not be lost (found in CI: a beacon dropped).

A Zenoh client drops a put while its session knows no matching subscriber, and it learns of
new subscribers from the router asynchronously; ``Bus.publish`` waits for the match.  Without
that wait this test lost 2 of 40 messages on the reference machine.
"""

from __future__ import annotations

import subprocess
import sys

import pytest

from covtrack.common.protocol import messages as m
from covtrack.common.protocol import topics
from covtrack.runtime.bus import Bus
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
