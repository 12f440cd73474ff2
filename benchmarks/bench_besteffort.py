"""What best-effort delivery costs per step against reliable delivery, measured in one run.

    .venv/bin/python -m benchmarks.bench_besteffort [--steps 30] [--repeats 2] [--loss 0.2]

The base scenario, distributed over Zenoh, every directed link losing ``--loss`` of its frames
(fault seed 1), with ``faults.delivery`` reliable and best-effort, the two alternating
``--repeats`` times so that both see the same machine.  Per delivery: the median
``step_wall_ms`` (steps after the first), the whole run's wall time per step (the supervisor's
recorder included: under best effort it also simulates the reliable run for ``divergence_m``),
data messages sent per step (every ``msgs_<Kind>`` column), the link layer's retransmissions
and acknowledgements per step, and the beacons missing per step.  Each run is checked against
its centralised run (``covtrack compare``).  Prints a Markdown table and the ratios.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from covtrack.common.scenario.schema import load
from covtrack.supervisor.output.compare import compare_runs
from covtrack.supervisor.output.rundir import read_metrics
from covtrack.supervisor.run.central import run_centralized
from covtrack.supervisor.run.distributed import Timeouts
from covtrack.supervisor.run.launch import run_distributed

DELIVERIES = ("reliable", "best-effort")


def _scenario(delivery: str, loss: float, steps: int):
    return load("scenarios/base.toml", [f"run.steps={steps}", f"faults.loss={loss}",
                                        "faults.seed=1", f'faults.delivery="{delivery}"'])


def one(delivery: str, loss: float, steps: int, tmp: Path, n: int) -> dict:
    sc = _scenario(delivery, loss, steps)
    run_id = f"be{n}{delivery[0]}{int(time.time() * 1000) % 10**7}"
    ref = tmp / f"{run_id}-central"
    run_centralized(sc, ref, rerun="off", progress=False)
    t0 = time.perf_counter()
    summary = run_distributed(sc, tmp / run_id, run_id, rerun="off", progress=False,
                              timeouts=Timeouts(step_s=300))
    wall = (time.perf_counter() - t0) * 1000.0 / steps
    rows = read_metrics(tmp / run_id)
    kinds = [k for k in rows[0] if k.startswith("msgs_") and k[5:6].isupper()]
    missing = [r["beacons_missing"] for r in rows]
    return {"ok": summary["outcome"] == "completed",
            "equal": compare_runs(tmp / run_id, ref) == [],
            "step_ms": statistics.median(r["step_wall_ms"] for r in rows[1:]),
            "run_ms": wall,
            "data": statistics.mean(sum(r[k] for k in kinds) for r in rows),
            "beacons": statistics.mean(r["msgs_AgentPos"] for r in rows),
            "retx": statistics.mean(r["msgs_retransmitted"] for r in rows),
            "acks": statistics.mean(r["msgs_acks"] for r in rows),
            "missing": statistics.mean(missing) if missing[0] == missing[0] else 0.0}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=30)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--loss", type=float, default=0.2)
    args = ap.parse_args()
    got: dict[str, list[dict]] = {d: [] for d in DELIVERIES}
    with tempfile.TemporaryDirectory() as tmp:
        for n in range(args.repeats):
            for d in DELIVERIES if n % 2 == 0 else DELIVERIES[::-1]:
                print(f"{d}, repeat {n} ...", flush=True)
                got[d].append(one(d, args.loss, args.steps, Path(tmp), n))
    print(f"\nbase, distributed, loss {args.loss:.0%} on every link, {args.steps} steps, "
          f"{args.repeats} runs each (mean of the runs)\n")
    cols = ("step_ms", "run_ms", "data", "beacons", "retx", "acks", "missing")
    print("| delivery | completed | = centralised | median ms/step | run ms/step | "
          "data msgs/step | beacons/step | retransmissions/step | acks/step | "
          "beacons missing/step |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    mean = {d: {c: statistics.mean(r[c] for r in got[d]) for c in cols} for d in DELIVERIES}
    for d in DELIVERIES:
        ok = all(r["ok"] for r in got[d])
        eq = all(r["equal"] for r in got[d])
        print(f"| {d} | {ok} | {eq} | " + " | ".join(f"{mean[d][c]:.1f}" for c in cols) + " |")
    ratio = {c: mean["best-effort"][c] / mean["reliable"][c] for c in cols[:4]
             if mean["reliable"][c]}
    print("\nbest-effort / reliable: " + ", ".join(f"{c} {v:.2f}" for c, v in ratio.items()))


if __name__ == "__main__":
    main()
