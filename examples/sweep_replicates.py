"""A sweep with replicates from Python: two formation velocities x two sensing radii, each run
with three seeds of localisation noise; the mean ± sd of the final sum of distances per point.

    python examples/sweep_replicates.py [OUT_DIR]
"""

import csv
import statistics
import sys
from pathlib import Path

import covtrack

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path("runs/sweeps")
    out.mkdir(parents=True, exist_ok=True)

    spec = out / "replicates.toml"  # a sweep file: a 2 x 2 grid, 3 seeds, a few steps
    spec.write_text(f"""
[sweep]
name = "replicates"
base = "{(ROOT / 'scenarios' / 'base.toml').as_posix()}"
steps = 8
metric = "sum_dist_to_center"
title = "Velocity x sensing radius, localisation noise 0.2 m"
ylabel = "sum of distances to O [m]"
set = ["agents.noise_std_m=0.2"]

[[vary]]
key = "targets.motion.velocity_m_per_step[0]"
values = [0.2, 0.4]
legend = "v = {{value:g}} m/step"

[[vary]]
key = "agents.sensing_radius_m"
values = [2.5, 3.0]
legend = "s = {{value:g}} m"

[replicates]
seeds = [1, 2, 3]  # run.seed of each replicate: the seed of the noise
""")
    s = covtrack.sweep(spec, out=out / "study", workers=2)
    path = Path(s["path"])
    with open(path / s["table"], newline="") as f:
        rows = list(csv.DictReader(f))
    points: dict[tuple, list[float]] = {}
    for r in rows:
        point = (r["targets.motion.velocity_m_per_step[0]"], r["agents.sensing_radius_m"])
        points.setdefault(point, []).append(float(r["final_sum_dist_to_center"]))
    for (v, radius), finals in points.items():
        print(f"v = {v} m/step, s = {radius} m: final sum d = {statistics.mean(finals):.2f} "
              f"± {statistics.stdev(finals):.2f} m over {len(finals)} seeds")
    print(f"{len(rows)} runs -> {path}; figures: {', '.join(s['figures'])}")
    failed = [c for c in s["cases"] if c["outcome"] != "completed"]
    return 1 if failed or len(points) != 4 else 0


if __name__ == "__main__":  # the sweep's worker processes are spawned: they import this
    sys.exit(main())
