"""A sweep with replicates from Python: two formation velocities x two sensing radii, each run
with three seeds of localisation noise; the mean ± sd of the final sum of distances per point.

    python examples/sweep_replicates.py [OUT_DIR]
"""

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
    s = covtrack.sweep(spec, out=out / "study", workers=2, progress=False)
    print(s)
    keys = ["targets.motion.velocity_m_per_step[0]", "agents.sensing_radius_m"]
    points = s.table.groupby(keys)["final_sum_dist_to_center"].agg(["mean", "std", "count"])
    for (v, radius), p in points.iterrows():
        print(f"v = {v:g} m/step, s = {radius:g} m: final sum d = {p['mean']:.2f} "
              f"± {p['std']:.2f} m over {int(p['count'])} seeds")
    print(f"{len(s.table)} runs -> {s.path}; figures: {', '.join(s.summary['figures'])}")
    failed = [c for c in s.cases if c["outcome"] != "completed"]
    return 1 if failed or len(points) != 4 else 0


if __name__ == "__main__":  # the sweep's worker processes are spawned: they import this
    sys.exit(main())
