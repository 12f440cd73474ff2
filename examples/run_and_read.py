"""A centralised run from Python, then its metrics and positions as arrays.

    python examples/run_and_read.py [OUT_DIR]
"""

import sys
from pathlib import Path

import covtrack

ROOT = Path(__file__).resolve().parents[1]

out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path("runs")
run = covtrack.simulate(ROOT / "scenarios" / "base.toml", {"run.steps": 20}, out=out)
H = run.metrics["cost_H"]
agents = run.positions("agents")
print(f"{run.path}: {run.outcome}, {len(H)} steps")
print(f"cost H: {H[0]:.1f} -> {H[-1]:.1f} m^4; targets covered at the end: "
      f"{int(run.metrics['targets_covered'][-1])} of {run.positions('targets').shape[1]}")
print(f"agent 0 moved from {agents[0, 0].round(3).tolist()} to {agents[-1, 0].round(3).tolist()} m")
