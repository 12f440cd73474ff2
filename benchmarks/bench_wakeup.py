"""What one message hop costs: Zenoh ping-pong through a router, by receive path and CPU idle mode.

    .venv/bin/python -m benchmarks.bench_wakeup [--n 2000]

Two client processes bounce a 60-byte payload through a router subprocess (all on 127.0.0.1),
``--n`` round trips per case.  Receive paths: ``callback`` (a Python callback puts the payload
on a ``queue.Queue`` that the main thread takes, as covtrack did before) and ``channel`` (the
main thread blocks on a Zenoh FIFO channel, as ``runtime.bus`` does now).  Each runs with
the CPUs free to halt when idle and, if this machine allows it, with a PM QoS request held
(``runtime.lowlatency``).  Prints the median and p90 round trip and the CPU time each
process spends per round trip.  Nothing is asserted; compare the rows of one run.
"""

from __future__ import annotations

import argparse
import queue
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def child(mode: str, role: str, endpoint: str, n: int) -> None:
    import zenoh

    from covtrack.runtime.session import client_config, open_session

    with open_session(client_config([endpoint])) as s:
        me, other = ("a", "b") if role == "ping" else ("b", "a")
        pub = s.declare_publisher(f"bench/wakeup/{other}",
                                  congestion_control=zenoh.CongestionControl.BLOCK,
                                  reliability=zenoh.Reliability.RELIABLE)
        if mode == "callback":
            q: queue.Queue[bytes] = queue.Queue()
            _sub = s.declare_subscriber(f"bench/wakeup/{me}",
                                        lambda sample: q.put(sample.payload.to_bytes()))
            get = q.get
        else:
            sub = s.declare_subscriber(f"bench/wakeup/{me}", zenoh.handlers.FifoChannel(1024))

            def get() -> bytes:
                return sub.handler.recv().payload.to_bytes()

        deadline = time.monotonic() + 10
        while not pub.matching_status.matching and time.monotonic() < deadline:
            time.sleep(0.01)
        time.sleep(0.3)
        payload = b"x" * 60
        cpu0 = time.process_time()
        if role == "ping":
            rtts = []
            for _ in range(n):
                t = time.perf_counter()
                pub.put(payload)
                get()
                rtts.append(time.perf_counter() - t)
            cpu = time.process_time() - cpu0
            pub.put(b"stop")
            rtts.sort()
            print(f"{statistics.median(rtts) * 1e6:.0f} {rtts[int(0.9 * n)] * 1e6:.0f} "
                  f"{cpu / n * 1e6:.0f}", flush=True)
        else:
            while (b := get()) != b"stop":
                pub.put(b)
            print(f"{(time.process_time() - cpu0) / n * 1e6:.0f}", flush=True)


def case(mode: str, endpoint: str, n: int) -> tuple[str, str]:
    argv = [sys.executable, __file__, "--child", mode, "--endpoint", endpoint, "--n", str(n)]
    pong = subprocess.Popen([*argv, "--role", "pong"], cwd=ROOT, stdout=subprocess.PIPE,
                            text=True)
    try:
        ping = subprocess.run([*argv, "--role", "ping"], cwd=ROOT, capture_output=True,
                              text=True, timeout=120)
        out, _ = pong.communicate(timeout=30)
    finally:
        if pong.poll() is None:
            pong.kill()
    return ping.stdout.strip(), out.strip()


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=2000, help="round trips per case")
    ap.add_argument("--child", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--role", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--endpoint", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        sys.path.insert(0, str(ROOT))
        child(args.child, args.role, args.endpoint, args.n)
        return
    sys.path.insert(0, str(ROOT))
    from covtrack.runtime.lowlatency import cpu_latency_request, unavailable_reason
    from covtrack.runtime.router import free_port

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = subprocess.Popen([sys.executable, "-m", "covtrack", "router", "-l", endpoint],
                              cwd=ROOT, stderr=subprocess.DEVNULL)
    try:
        time.sleep(0.7)
        why_not = unavailable_reason()
        modes = [False] if why_not else [False, True]
        if why_not:
            print(f"low-latency rows not measured: {why_not}")
        print(f"\n{args.n} round trips per case, 60-byte payload, client -> router -> client\n")
        print("| receive path | CPUs when idle | RTT median µs | RTT p90 µs | "
              "CPU per RTT µs (ping, pong) |")
        print("|---|---|---|---|---|")
        for low in modes:
            with cpu_latency_request(low):
                for mode in ("callback", "channel"):
                    ping, pong = case(mode, endpoint, args.n)
                    med, p90, cpu = ping.split()
                    idle = "poll (PM QoS 0)" if low else "halt"
                    print(f"| {mode} | {idle} | {med} | {p90} | {cpu}, {pong} |", flush=True)
    finally:
        router.terminate()
        router.wait(timeout=10)


if __name__ == "__main__":
    main()
