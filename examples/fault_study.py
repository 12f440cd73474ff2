"""Faults change time, not results: the same scenario distributed with 20 % loss and 5 ms
latency on every link, against the centralised reference.

    python examples/fault_study.py [OUT_DIR]
"""

import sys
from pathlib import Path

import covtrack

out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path("runs")
steps = {"run.steps": 8}
ref = covtrack.simulate("base", steps, out=out, rerun="off", progress=False)
lossy = covtrack.simulate("base", steps, mode="distributed", out=out, rerun="off",
                          progress=False, loss=0.2, latency_ms=5.0, fault_seed=1)
same = covtrack.compare(ref, lossy)
sent = int(lossy.metrics["msgs_retransmitted"].sum())
print(f"distributed with 20 % loss: {lossy.outcome}, {sent} frames retransmitted, "
      f"{len(same.differences)} differences from the centralised run")
sys.exit(0 if same.equal and lossy.outcome == "completed" else 1)
