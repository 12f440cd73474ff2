"""Faults change time, not results: the same scenario distributed with 20 % loss and 5 ms
latency on every link, against the centralised reference.

    python examples/fault_study.py [OUT_DIR]
"""

import sys
from pathlib import Path

import covtrack
from covtrack.supervisor.output.compare import compare_runs

ROOT = Path(__file__).resolve().parents[1]
BASE = ROOT / "scenarios" / "base.toml"

out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path("runs")
steps = {"run.steps": 8}
ref = covtrack.simulate(BASE, steps, out=out)
lossy = covtrack.simulate(BASE, steps, mode="distributed", out=out,
                          faults={"loss": 0.2, "latency_ms": 5.0, "seed": 1})
diffs = compare_runs(ref.path, lossy.path)
sent = int(lossy.metrics["msgs_retransmitted"].sum())
print(f"distributed with 20 % loss: {lossy.outcome}, {sent} frames retransmitted, "
      f"{len(diffs)} differences from the centralised run")
sys.exit(1 if diffs or lossy.outcome != "completed" else 0)
