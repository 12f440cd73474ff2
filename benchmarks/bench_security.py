"""The cost of closed runs and of the frames' MACs, in one run.

    .venv/bin/python -m benchmarks.bench_security [--repeat 4] [--steps 60] [--sizes 6,100]

The cost per frame of the MAC (``runtime.seal``): seal at the sender plus open and the replay
check at the receiver, for payloads of 64 B, 1 KiB and 16 KiB, median of ``--rounds`` rounds of
20000 frames, in this process.

Then, for each agent count of ``--sizes`` (6: ``scenarios/base.toml``; more: the crowd of
``benchmarks.bench_scale``), runs the scenario as real processes ``--repeat`` times closed (the
default: every process its own Zenoh user and password, the router's access control on every
message) and as many times ``--open`` (no credentials, no rules; the frames are sealed in both),
in ABBA order so that a drift of the machine's load falls on both alike.  Prints, per mode, the
median ms/step of each run (steps 1 to the end, step 0 holds the start-up), the median over
runs, the start-up and the ratio closed / open; and the frames of a step (every process's
sent frames and acks, from metrics.csv) times the MAC's cost per frame: the CPU the MACs take
per step, summed over all processes, to set against the step time.  Every run must equal the
centralised one.  Numbers depend on the load: compare the ratio.

Then the cost per message: a client puts a 64-byte frame on its link to another client, which
echoes it back, through a router in this process, closed (users, the run's rules) or open,
alternating ``--rounds`` times, 2000 round trips each; it prints the median round trip.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import threading
import time
from pathlib import Path

import zenoh

from covtrack.common.protocol import topics
from covtrack.common.scenario.schema import load
from covtrack.runtime import access
from covtrack.runtime.access import RunAccess
from covtrack.runtime.router import free_port, run_router
from covtrack.runtime.seal import LinkKeys, Sealer, new_master
from covtrack.runtime.session import client_config, open_session
from covtrack.supervisor.output.compare import compare_runs
from covtrack.supervisor.output.rundir import read_metrics
from covtrack.supervisor.run import launch
from covtrack.supervisor.run.central import run_centralized
from covtrack.supervisor.run.distributed import Timeouts

MODES = ("closed", "open")
PAYLOADS = (64, 1024, 16384)


def mac_cost_us(size: int, frames: int = 20000) -> float:
    """µs to seal one frame of ``size`` bytes at agent 0 and open and check it at agent 1."""
    master, a0, a1 = new_master(), ("agent", 0), ("agent", 1)
    tx = Sealer(a0, LinkKeys(a0, "bench", master=master))
    rx = Sealer(a1, LinkKeys(a1, "bench", master=master))
    body = b"x" * size
    t0 = time.perf_counter()
    for _ in range(frames):
        opened, counter = rx.open(a0, tx.seal(a1, body))
        rx.fresh(a0, counter)
    return (time.perf_counter() - t0) / frames * 1e6


def macs(rounds: int) -> dict[int, float]:
    got = {size: statistics.median(mac_cost_us(size) for _ in range(rounds))
           for size in PAYLOADS}
    print(f"\nMAC per frame (seal + open + replay check), median of {rounds} rounds of 20000\n")
    print("| payload B | µs per frame |")
    print("|---|---|")
    for size, us in got.items():
        print(f"| {size} | {us:.2f} |")
    return got


def frames_per_step(out: Path) -> float:
    """Median frames sent in a step by all processes (every kind, acks, retransmissions)."""
    rows = read_metrics(out)[1:]
    kinds = [k for k in rows[0] if k.startswith("msgs_") and not k.startswith(
        ("msgs_rejected", "msgs_lost", "msgs_stale"))]
    return statistics.median(sum(int(r[k]) for k in kinds) for r in rows)


def one_run(sc, tmp: Path, mode: str, n: int, reference: Path) -> tuple[float, float, float]:
    """(median ms/step without step 0, start-up s, frames per step) of one distributed run."""
    out = tmp / f"{mode}-{n}"
    summary = launch.run_distributed(sc, out, f"bench-{mode}-{n}-{free_port()}", rerun="off",
                                     progress=False, timeouts=Timeouts(step_s=60.0),
                                     open_run=mode == "open")
    assert summary["outcome"] == "completed", summary["error"]
    assert summary["access"] == mode, summary["access"]
    assert compare_runs(out, reference) == [], f"{mode} run {n} differs from the centralised"
    ms = [r["step_wall_ms"] for r in read_metrics(out)[1:]]
    return statistics.median(ms), summary["startup_s"], frames_per_step(out)


def round_trips(mode: str, n: int = 2000) -> float:
    """Median µs of a put from agent 0 to agent 1 and its echo, through a router."""
    run, a0, a1 = "benchrt", ("agent", 0), ("agent", 1)
    acc = RunAccess.generate(run, access.processes(2, 0)) if mode == "closed" else None
    ep, stop = f"tcp/127.0.0.1:{free_port()}", threading.Event()
    router = threading.Thread(target=run_router, args=([ep], stop), kwargs={"access": acc})
    router.start()

    def session(who):
        cred = None if acc is None else acc.credentials(who)
        return open_session(access.client_auth(client_config([ep], timeout_ms=5000), cred))

    block = zenoh.CongestionControl.BLOCK
    try:
        with session(a0) as s0, session(a1) as s1:
            back = s1.declare_publisher(topics.link(run, *a0, *a1), congestion_control=block)
            s1.declare_subscriber(topics.inbox_all(run, *a1), lambda smp: back.put(smp.payload))
            inbox = s0.declare_subscriber(topics.inbox_all(run, *a0),
                                          zenoh.handlers.FifoChannel(16))
            out = s0.declare_publisher(topics.link(run, *a1, *a0), congestion_control=block)
            while not (out.matching_status.matching and back.matching_status.matching):
                time.sleep(0.01)
            times = []
            for _ in range(n):
                t0 = time.perf_counter()
                out.put(b"x" * 64)
                inbox.handler.recv()
                times.append(time.perf_counter() - t0)
    finally:
        stop.set()
        router.join()
    return statistics.median(times[n // 10:]) * 1e6


def micro(rounds: int) -> None:
    got: dict[str, list[float]] = {m: [] for m in MODES}
    for i in range(rounds):
        for mode in MODES if i % 2 == 0 else MODES[::-1]:
            got[mode].append(round_trips(mode))
    print(f"\nround trip client -> router -> client -> router -> client, 64 B, {rounds} rounds "
          "of 2000 alternating\n")
    print("| mode | µs (median of rounds) | rounds' medians |")
    print("|---|---|---|")
    for mode in MODES:
        print(f"| {mode} | {statistics.median(got[mode]):.0f} | "
              + ", ".join(f"{v:.0f}" for v in got[mode]) + " |")
    ratio = statistics.median(got["closed"]) / statistics.median(got["open"])
    print(f"\nratio closed / open: {ratio:.3f}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--repeat", type=int, default=4, help="runs per mode (ABBA order)")
    p.add_argument("--steps", type=int, default=60, help="steps per run")
    p.add_argument("--sizes", default="6,100", help="agent counts, comma-separated")
    p.add_argument("--rounds", type=int, default=10, help="rounds of the per-message figures")
    p.add_argument("--micro-only", action="store_true", help="only the per-message figures")
    args = p.parse_args()
    cost = macs(args.rounds)
    if not args.micro_only:
        for n in (int(v) for v in args.sizes.split(",")):
            runs(args, n, cost[PAYLOADS[0]])
    micro(args.rounds)


def scenario(n: int, steps: int):
    if n == 6:
        return load("scenarios/base.toml", [f"run.steps={steps}"])
    from benchmarks.bench_scale import scenario as crowd

    return crowd(n, steps)


def runs(args, n_agents: int, mac_us: float) -> None:
    sc = scenario(n_agents, args.steps)
    results: dict[str, list[tuple[float, float, float]]] = {m: [] for m in MODES}
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        reference = tmp / "central"
        run_centralized(sc, reference, rerun="off", progress=False)
        order = [MODES[0] if i % 4 in (0, 3) else MODES[1] for i in range(2 * args.repeat)]
        for n, mode in enumerate(order):
            results[mode].append(one_run(sc, tmp, mode, n, reference))
            print(f"  N = {n_agents}, run {n + 1}/{len(order)} {mode}: "
                  f"{results[mode][-1][0]:.1f} ms/step", flush=True)
    print(f"\nN = {n_agents} agents, {sc.n_targets} targets, {args.steps} steps, "
          f"{args.repeat} runs per mode, ABBA order\n")
    print("| mode | ms/step (median of runs) | runs' medians | start-up s (median) | frames "
          "per step | MAC CPU ms per step (all processes) |")
    print("|---|---|---|---|---|---|")
    med = {}
    for mode in MODES:
        ms = [r[0] for r in results[mode]]
        med[mode] = statistics.median(ms)
        each = ", ".join(f"{v:.1f}" for v in ms)
        startup = statistics.median(r[1] for r in results[mode])
        frames = statistics.median(r[2] for r in results[mode])
        print(f"| {mode} | {med[mode]:.1f} | {each} | {startup:.2f} | {frames:.0f} | "
              f"{frames * mac_us / 1e3:.2f} |")
    print(f"\nratio closed / open: {med['closed'] / med['open']:.3f}")


if __name__ == "__main__":
    main()
