"""Step time and messages per step under link faults, on the base scenario.

    .venv/bin/python -m benchmarks.bench_faults [--steps 6]

Loss 0, 5, 10, 20, 40 % x latency 0, 5, 20 ms (jitter 0) on every directed link; each run
is checked against the centralised run.  Messages per step count every data frame sent by
kind, plus the link layer's acknowledgements and retransmissions.  Prints a Markdown table.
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

DATA = ("StepPrepare", "TargetPos", "StepStart", "Rect", "AgentPos", "Ghs", "Done")


def one(loss: float, latency: float, steps: int, tmp: Path, reference: Path) -> dict:
    sc = load("scenarios/base.toml", [f"run.steps={steps}", f"faults.loss={loss}",
                                      f"faults.latency_ms={latency}", "faults.seed=1"])
    run_id = f"bf{int(loss * 100)}l{int(latency)}t{int(time.time() * 1000) % 10**7}"
    out = tmp / run_id
    summary = run_distributed(sc, out, run_id, rerun="off", progress=False,
                              timeouts=Timeouts(step_s=300))
    rows = read_metrics(out)
    ms = [r["step_wall_ms"] for r in rows[1:]]
    per = {k: statistics.mean(r[f"msgs_{k}"] for r in rows)
           for k in ("retransmitted", "acks", "lost")}
    data = statistics.mean(sum(r[f"msgs_{k}"] for k in DATA) for r in rows)
    return {"loss": loss, "latency": latency, "ok": summary["outcome"] == "completed",
            "equal": compare_runs(out, reference) == [], "med": statistics.median(ms),
            "p95": sorted(ms)[min(len(ms) - 1, int(0.95 * len(ms)))], "data": data, **per}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=6)
    args = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        ref = tmp / "central"
        run_centralized(load("scenarios/base.toml", [f"run.steps={args.steps}"]), ref,
                        rerun="off", progress=False)
        for latency in (0.0, 5.0, 20.0):
            for loss in (0.0, 0.05, 0.10, 0.20, 0.40):
                print(f"loss {loss:.0%} latency {latency:.0f} ms ...", flush=True)
                rows.append(one(loss, latency, args.steps, tmp, ref))
    print("\n| loss | latency ms | completed | = centralised | median ms/step | p95 ms/step | "
          "data msgs/step | retransmissions/step | acks/step | frames lost/step |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['loss']:.0%} | {r['latency']:.0f} | {'yes' if r['ok'] else 'NO'} | "
              f"{'yes' if r['equal'] else 'NO'} | {r['med']:.0f} | {r['p95']:.0f} | "
              f"{r['data']:.0f} | {r['retransmitted']:.0f} | {r['acks']:.0f} | "
              f"{r['lost']:.0f} |")


if __name__ == "__main__":
    main()
