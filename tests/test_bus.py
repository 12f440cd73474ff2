"""Bus over a real Zenoh router on loopback: a router subprocess, clients in-process or spawned.

Every wait is bounded; every subprocess is stopped by pid in a finally block.
"""

import json
import os
import selectors
import signal
import statistics
import subprocess
import sys
import textwrap
import threading
import time
from contextlib import ExitStack, contextmanager
from pathlib import Path

import msgpack
import pytest
import zenoh

from covtrack.common.defaults import LEASE_MS
from covtrack.common.protocol import messages as m
from covtrack.common.protocol import topics
from covtrack.runtime.bus import Bus, Presence
from covtrack.runtime.router import free_port, run_router
from covtrack.runtime.session import (
    apply_zenoh_config_file,
    client_config,
    open_session,
    router_config,
)

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[1]
WAIT_S = 5.0

# A spawned client process: declares itself alive, prints "ready", lives until stdin closes.
CHILD = textwrap.dedent(
    """
    import sys
    from covtrack.runtime.bus import Bus
    from covtrack.runtime.session import client_config, open_session
    endpoint, run, pid, lease_ms = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
    with open_session(client_config([endpoint], timeout_ms=5000, lease_ms=lease_ms)) as session:
        bus = Bus(session, run)  # keep it: a dropped Bus drops its token
        bus.declare_alive("agent", pid)
        print("ready", flush=True)
        sys.stdin.read()
    """
)


def stop_process(proc: subprocess.Popen) -> int:
    """Stop ``proc`` (by its pid): SIGTERM, then SIGKILL after 5 s. Returns its exit status."""
    if proc.poll() is None:
        os.kill(proc.pid, signal.SIGTERM)
        try:
            return proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            os.kill(proc.pid, signal.SIGKILL)
    return proc.wait(timeout=5)


def start_router(endpoint: str, log: Path) -> subprocess.Popen:
    with log.open("w") as err:
        return subprocess.Popen(
            [sys.executable, "-m", "covtrack", "router", "-l", endpoint],
            cwd=ROOT,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=err,
        )


@pytest.fixture(scope="module")
def router(tmp_path_factory):
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    proc = start_router(endpoint, tmp_path_factory.mktemp("router") / "router.log")
    try:
        yield endpoint
    finally:
        stop_process(proc)


@contextmanager
def buses(endpoint: str, run: str, count: int, **limits):
    """``count`` Bus objects of ``run``, each over its own client session."""
    with ExitStack() as stack:
        sessions = [
            stack.enter_context(open_session(client_config([endpoint], timeout_ms=5000)))
            for _ in range(count)
        ]
        yield [stack.enter_context(Bus(s, run, **limits)) for s in sessions]


def wait_for(bus: Bus, predicate, timeout: float = WAIT_S):
    """The first queued item satisfying ``predicate``; fails, listing what came, after timeout."""
    deadline, seen = time.monotonic() + timeout, []
    while (left := deadline - time.monotonic()) > 0:
        item = bus.get(left)
        if item is not None and predicate(item):
            return item
        seen.append(item)
    pytest.fail(f"nothing matching within {timeout} s; got {seen}")


def wait_presence(bus: Bus, kind: str, pid: int, alive: bool, timeout: float = WAIT_S):
    return wait_for(bus, lambda item: item[1] == Presence(kind, pid, alive), timeout)


def wait_presences(bus: Bus, expected: set[Presence], timeout: float = WAIT_S) -> None:
    """Wait until every Presence of ``expected`` came, in any order (history has none)."""
    missing = set(expected)
    deadline = time.monotonic() + timeout
    while missing and (left := deadline - time.monotonic()) > 0:
        item = bus.get(left)
        if item is not None:
            missing.discard(item[1])
    assert not missing, f"not seen within {timeout} s: {missing}"


def wait_counter(bus: Bus, name: str, value: int, timeout: float = WAIT_S) -> None:
    """Poll ``bus.counters()[name]`` (bounded) until it reaches ``value``."""
    deadline = time.monotonic() + timeout
    while bus.counters().get(name, 0) < value and time.monotonic() < deadline:
        time.sleep(0.005)
    assert bus.counters().get(name, 0) == value, bus.counters()


def ready(subscriber: Bus, watcher: Bus, pid: int) -> None:
    """The readiness rule: subscriptions are declared, then the token; wait until it is seen."""
    subscriber.declare_alive("agent", pid)
    watcher.watch_alive()
    wait_presence(watcher, "agent", pid, True)


def read_line(proc: subprocess.Popen, timeout: float = WAIT_S) -> str:
    with selectors.DefaultSelector() as sel:
        sel.register(proc.stdout, selectors.EVENT_READ)
        if not sel.select(timeout):
            pytest.fail(f"process {proc.pid} printed nothing within {timeout} s")
    return proc.stdout.readline().strip()


def spawn_child(endpoint: str, run: str, pid: int, lease_ms: int = 10_000) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-c", CHILD, endpoint, run, str(pid), str(lease_ms)],
        cwd=ROOT,
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )


def one_of_each(run: str, aid: int) -> list[tuple[str, m.Message]]:
    done = m.Done(4, aid, (0.0, 1.0), (0.5, 1.0), (1.0, 1.0), ((0.0, 0.0), (2.0, 0.0), (1.0, 2.0)),
                  (0, 1), (1,), True, {"sent.Ghs": 12}, None)  # fmt: skip
    agent, target = topics.inbox(run, "agent", aid), topics.inbox(run, "target", 1)
    sup = topics.inbox(run, "supervisor", 0)
    return [
        (target, m.StepPrepare(4)),
        (sup, m.TargetPos(4, 1, (3.0, 4.0))),
        (agent, m.StepStart(4, (aid,), (0, 1, aid))),
        (agent, m.Rect(4, (-1.0, 5.0, -2.0, 6.0))),
        (agent, m.AgentPos(4, aid, (0.0, 1.0))),
        (agent, m.Ghs(4, 0, aid, (1, 4, 0, (1.5, 0, aid)))),
        (sup, done),
        (target, m.Stop(4, "test over")),
    ]


def test_every_kind_round_trips_through_the_router(router):
    run, aid = "roundtrip", 2
    with buses(router, run, 2, n_agents=3, n_targets=2) as (sup, agent):
        # the first subscription is the loop's channel, the others callbacks: both paths
        for key in (topics.inbox(run, "agent", aid), topics.inbox(run, "target", 1),
                    topics.inbox(run, "supervisor", 0)):
            agent.subscribe(key)
        ready(agent, sup, aid)
        sent = one_of_each(run, aid)
        for key, msg in sent:
            sup.publish(key, msg)
        got = [agent.get(WAIT_S) for _ in sent]
        # one callback thread per subscriber: order holds per subscription, not across them
        assert sorted(got, key=repr) == sorted(sent, key=repr)
        kinds = {msg.KIND for _, msg in sent}
        assert sup.counters() == {f"sent.{k}": 1 for k in kinds}
        assert agent.counters() == {f"recv.{k}": 1 for k in kinds}
        assert agent.get(0.05) is None


def test_order_is_kept_on_one_subscription(router):
    run = "order"
    with buses(router, run, 2) as (sender, receiver):
        receiver.subscribe(topics.inbox(run, "agent", 0))
        ready(receiver, sender, 0)
        for step in range(200):
            sender.publish(topics.inbox(run, "agent", 0), m.Ghs(step, 1, 0, (step,)))
        steps = [receiver.get(WAIT_S)[1].step for _ in range(200)]
        assert steps == list(range(200))


def test_garbage_is_counted_and_dropped(router):
    run = "garbage"
    with buses(router, run, 2, n_agents=3) as (sender, receiver):
        receiver.subscribe(topics.inbox(run, "agent", 1))
        ready(receiver, sender, 0)
        garbage = [
            b"",
            b"\xc1",
            b"not msgpack at all",
            msgpack.packb([1, "Nope", 0]),
            msgpack.packb([99, "AgentPos", 0, 1, [0.0, 0.0]]),
            msgpack.packb([1, "AgentPos", 0, 1, [float("nan"), 0.0]]),
            m.encode(m.AgentPos(0, 7, (0.0, 0.0))),  # agent 7 of 3
        ]
        for payload in garbage:
            sender.session.put(topics.inbox(run, "agent", 1), payload)
        good = m.AgentPos(1, 1, (2.0, 3.0))
        sender.publish(topics.inbox(run, "agent", 1), good)
        assert receiver.get(WAIT_S) == (topics.inbox(run, "agent", 1), good)  # it survived
        assert receiver.counters() == {"recv.AgentPos": 1, "rejected": len(garbage)}
        assert receiver.last_reject.endswith("AgentPos.agent_id: unknown agent id 7 (n=3)")
        assert receiver.get(0.05) is None


def test_bus_refuses_keys_of_other_runs(router):
    with buses(router, "mine", 1) as (bus,):
        with pytest.raises(ValueError, match="outside run"):
            bus.publish(topics.inbox("theirs", "agent", 0), m.AgentPos(0, 0, (0.0, 0.0)))
        with pytest.raises(ValueError, match="outside run"):
            bus.subscribe(topics.run_all("theirs"))
        with pytest.raises(ValueError, match="invalid key expression"):
            bus.subscribe("covtrack/mine//x")
        assert bus.counters() == {}


def test_two_runs_on_one_router_do_not_mix(router):
    with buses(router, "run1", 2) as (pub1, sub1), buses(router, "run2", 2) as (pub2, sub2):
        for run, pub, sub in (("run1", pub1, sub1), ("run2", pub2, sub2)):
            sub.subscribe(topics.inbox(run, "agent", 0))
            sub.subscribe(topics.inbox(run, "agent", 1))
            ready(sub, pub, 0)
        for run, pub, step in (("run1", pub1, 1), ("run2", pub2, 2)):
            pub.publish(topics.inbox(run, "agent", 0), m.AgentPos(step, 0, (0.0, 0.0)))
            pub.publish(topics.inbox(run, "agent", 1), m.StepStart(step, (), (0,)))
        for sub, step in ((sub1, 1), (sub2, 2)):
            got = [sub.get(WAIT_S) for _ in range(2)]
            assert {msg.step for _, msg in got} == {step}
            assert sub.get(0.2) is None  # nothing of the other run
        # liveliness is per run as well: run1's watcher saw only run1's token
        assert pub1.get(0.05) is None and pub2.get(0.05) is None


def test_liveliness_appear_and_vanish_on_sigkill(router):
    run = "alive-kill"
    child = spawn_child(router, run, 5)
    try:
        assert read_line(child) == "ready"
        with buses(router, run, 1) as (watcher,):
            watcher.watch_alive()  # the token predates the watcher: history=True reports it
            assert wait_presence(watcher, "agent", 5, True)[0] == topics.alive(run, "agent", 5)
            t0 = time.monotonic()
            os.kill(child.pid, signal.SIGKILL)
            wait_presence(watcher, "agent", 5, False, timeout=2.0)
            print(f"\nSIGKILL seen through liveliness after {1e3 * (time.monotonic() - t0):.1f} ms")
    finally:
        stop_process(child)


def test_liveliness_vanish_on_clean_exit_and_on_hang(router):
    run = "alive-exit"
    clean, hung = spawn_child(router, run, 1), spawn_child(router, run, 2, lease_ms=1000)
    try:
        assert read_line(clean) == "ready" and read_line(hung) == "ready"
        with buses(router, run, 1) as (watcher,):
            watcher.watch_alive()
            wait_presences(watcher, {Presence("agent", 1, True), Presence("agent", 2, True)})
            clean.stdin.close()  # the child leaves its `with` block: the session closes
            wait_presence(watcher, "agent", 1, False, timeout=2.0)
            assert clean.wait(timeout=WAIT_S) == 0
            t0 = time.monotonic()
            os.kill(hung.pid, signal.SIGSTOP)  # alive but silent: seen only when the lease ends
            wait_presence(watcher, "agent", 2, False, timeout=4.0)
            assert 0.5 < time.monotonic() - t0 < 4.0
    finally:
        stop_process(clean)
        if hung.poll() is None:
            os.kill(hung.pid, signal.SIGKILL)  # delivered to a stopped process too
        stop_process(hung)


def test_watching_one_kind_sees_only_its_tokens(router):
    """A robot watches the supervisor's token only (`runtime.transport.open_transport`)."""
    run = "alive-kind"
    with buses(router, run, 2) as (watcher, other):
        other.declare_alive("agent", 3)
        other.declare_alive("target", 1)
        other.declare_alive("supervisor", 0)
        watcher.watch_alive("supervisor")
        assert wait_presence(watcher, "supervisor", 0, True)[0] == \
            topics.alive(run, "supervisor", 0)
        deadline, others = time.monotonic() + 0.5, []
        while (left := deadline - time.monotonic()) > 0:
            item = watcher.get(left)
            if item is not None:
                others.append(item)
        assert others == []


def test_malformed_liveliness_key_is_counted(router):
    run = "alive-bad"
    with buses(router, run, 2) as (watcher, other):
        token = other.session.liveliness().declare_token(f"covtrack/{run}/alive/robot/1")
        other.declare_alive("agent", 4)
        watcher.watch_alive()
        wait_presence(watcher, "agent", 4, True)
        wait_counter(watcher, "rejected", 1)
        assert watcher.counters() == {"rejected": 1}
        assert watcher.get(0.05) is None  # the malformed token gave no Presence
        assert "robot" in watcher.last_reject
        token.undeclare()


def test_client_without_router_fails_fast_with_clear_error():
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    t0 = time.monotonic()
    with pytest.raises(ConnectionError, match=rf"{endpoint}.*is the router running"):
        with open_session(client_config([endpoint], timeout_ms=300)):
            pass
    assert 0.25 < time.monotonic() - t0 < 3.0


def test_start_order_does_not_matter_and_router_stops_on_sigterm(tmp_path):
    endpoint, log = f"tcp/127.0.0.1:{free_port()}", tmp_path / "router.log"
    opened = {}

    def connect_early():
        with open_session(client_config([endpoint], timeout_ms=30_000)) as session:
            opened["t"] = time.monotonic()
            opened["routers"] = [str(z) for z in session.info.routers_zid()]

    client = threading.Thread(target=connect_early, daemon=True)
    client.start()
    time.sleep(0.2)  # the client is already retrying when the router starts
    proc = start_router(endpoint, log)
    try:
        # from the moment the router listens (its start-up is not the client's retry): within
        # two of the client's longest retry periods (500 ms), not Zenoh's default 4 s
        deadline = time.monotonic() + WAIT_S
        while f"listening on {endpoint}" not in log.read_text() and time.monotonic() < deadline:
            time.sleep(0.005)
        t_listen = time.monotonic()
        client.join(timeout=WAIT_S)
        assert not client.is_alive() and len(opened["routers"]) == 1
        assert opened["t"] - t_listen < 1.0
    finally:
        status = stop_process(proc)
    assert status == 0
    text = log.read_text()
    assert f"listening on {endpoint}" in text and "stopping (signal)" in text


def test_router_on_a_taken_port_exits_with_clear_error(router):
    proc = subprocess.run(
        [sys.executable, "-m", "covtrack", "router", "-l", router],
        cwd=ROOT, capture_output=True, text=True, timeout=20,
    )  # fmt: skip
    assert proc.returncode == 2  # the CLI's status for a ConnectionError
    assert "cannot open a Zenoh router session" in proc.stderr
    assert "Address already in use" in proc.stderr


def test_router_in_process_stops_on_event():
    endpoint, stop = f"tcp/127.0.0.1:{free_port()}", threading.Event()
    thread = threading.Thread(target=run_router, args=([endpoint], stop), daemon=True)
    thread.start()
    try:
        with open_session(client_config([endpoint], timeout_ms=5000)) as session:
            assert len(list(session.info.routers_zid())) == 1
    finally:
        stop.set()
        thread.join(timeout=WAIT_S)
    assert not thread.is_alive()


def test_router_exits_when_its_parent_is_gone():
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    not_its_parent = os.getppid()  # the router's parent is this process
    proc = subprocess.run(
        [sys.executable, "-m", "covtrack", "router", "-l", endpoint,
         "--parent", str(not_its_parent)],
        cwd=ROOT, capture_output=True, text=True, timeout=20,
    )  # fmt: skip
    assert proc.returncode == 0
    assert f"listening on {endpoint}" in proc.stderr
    assert "stopping (parent gone)" in proc.stderr


def test_configs():
    client = client_config(["tcp/127.0.0.1:1"], timeout_ms=250, lease_ms=1000)
    assert json.loads(client.get_json("mode")) == "client"
    assert json.loads(client.get_json("connect/endpoints")) == ["tcp/127.0.0.1:1"]
    assert json.loads(client.get_json("connect/timeout_ms")) == 250
    assert json.loads(client.get_json("transport/link/tx/lease")) == 1000
    router_cfg = router_config(["tcp/127.0.0.1:2"])
    assert json.loads(router_cfg.get_json("mode")) == "router"
    assert json.loads(router_cfg.get_json("listen/endpoints")) == ["tcp/127.0.0.1:2"]
    assert json.loads(router_cfg.get_json("transport/link/tx/lease")) == LEASE_MS == 1000
    assert json.loads(client_config(["tcp/127.0.0.1:1"]).get_json("connect/timeout_ms")) == 30_000
    assert apply_zenoh_config_file(client, None) is client  # no file: unchanged
    for cfg in (client, router_cfg):
        assert json.loads(cfg.get_json("scouting/multicast/enabled")) is False
        assert json.loads(cfg.get_json("scouting/gossip/enabled")) is False
    for bad in ([], "tcp/127.0.0.1:1", [""], [3]):
        with pytest.raises(ValueError, match="endpoints"):
            client_config(bad)
    with pytest.raises(ValueError, match="timeout_ms"):
        client_config(["tcp/127.0.0.1:1"], timeout_ms=0)
    with pytest.raises(ValueError, match="lease_ms"):
        client_config(["tcp/127.0.0.1:1"], lease_ms=-5)
    assert isinstance(client, zenoh.Config)


def test_round_trip_latency_via_router(router):
    """Ping-pong through the router with an echo loop on its own thread; prints the median."""
    run, n = "latency", 300
    with buses(router, run, 2) as (pinger, echoer):
        echoer.subscribe(topics.inbox(run, "agent", 1))
        pinger.subscribe(topics.inbox(run, "supervisor", 0))
        ready(echoer, pinger, 1)  # the pinger knows the echoer listens ...
        pinger.declare_alive("supervisor", 0)
        echoer.watch_alive()
        wait_presence(echoer, "supervisor", 0, True)  # ... and the other way round

        def is_message(item):
            return not isinstance(item[1], Presence)

        def echo():
            for _ in range(n):
                item = wait_for(echoer, is_message)
                echoer.publish(topics.inbox(run, "supervisor", 0), item[1])

        thread = threading.Thread(target=echo, daemon=True)
        thread.start()
        rtts = []
        for step in range(n):
            msg = m.AgentPos(step, 1, (float(step), 0.5))
            t0 = time.perf_counter()
            pinger.publish(topics.inbox(run, "agent", 1), msg)
            assert wait_for(pinger, is_message) == (topics.inbox(run, "supervisor", 0), msg)
            rtts.append(time.perf_counter() - t0)
        thread.join(timeout=WAIT_S)
        rtts.sort()
        print(f"\nround trip via router (AgentPos, {len(m.encode(msg))} B, encode+decode x2): "
              f"median {1e3 * statistics.median(rtts):.3f} ms, "
              f"p90 {1e3 * rtts[int(0.9 * n)]:.3f} ms")  # fmt: skip
