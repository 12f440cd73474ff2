"""A centralised run from Python, then its metrics and positions as tables and arrays.

    python examples/run_and_read.py [OUT_DIR]
"""

import sys
from pathlib import Path

import covtrack

out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path("runs")
run = covtrack.simulate("base", {"run.steps": 20}, out=out, rerun="off", progress=False)
print(run)
H = run.metrics["cost_H"]  # a pandas Series, one value per step
agents = run.trajectories("agents")  # (steps, agents, 2)
targets = run.positions.query("kind == 'target'")  # the long table, one row per robot and step
print(f"{run.path}: {run.outcome}, {len(H)} steps")
print(f"cost H: {H.iloc[0]:.1f} -> {H.iloc[-1]:.1f} m^4; targets covered at the end: "
      f"{run.metrics['targets_covered'].iloc[-1]} of {targets['id'].nunique()}")
print(f"agent 0 moved from {agents[0, 0].round(3).tolist()} to {agents[-1, 0].round(3).tolist()} m")
