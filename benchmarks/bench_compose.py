"""Step time in containers against local processes: the base scenario, the same run, ABAB.

    .venv/bin/python -m benchmarks.bench_compose [--repeat 2] [--steps 60]

Needs the images (``make images``) and a Docker engine.  In a temporary copy of the repository
it alternates ``--repeat`` times: the compose run of docs/deployment.md (router, supervisor,
6 agents and 12 targets as containers, ``docker-compose run --rm supervisor``) and
``covtrack run scenarios/base.toml`` (local processes), both recording to a file.  Prints, per
run, the median ``step_wall_ms`` of steps 1 to the end (step 0 holds the start-up) and the wall
time of the whole command, then the medians and the ratio containers / local.  Every run must
equal the centralised one.  Numbers depend on the load: compare the ratio.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from covtrack.runtime.router import free_port
from covtrack.supervisor.output.compare import compare_runs
from covtrack.supervisor.output.rundir import read_metrics

ROOT = Path(__file__).resolve().parents[1]
IGNORE = shutil.ignore_patterns(".venv", "build", "runs", ".git", "__pycache__", "*.egg-info")
COVTRACK = [sys.executable, "-m", "covtrack"]


def _run(cmd: list[str], cwd: Path, env: dict) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, cwd=cwd, env=env, check=True, stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL, timeout=900)
    return time.perf_counter() - t0


def _median_step_ms(run: Path) -> float:
    return statistics.median(r["step_wall_ms"] for r in read_metrics(run)[1:])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--steps", type=int, default=60)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        repo = Path(tmp) / "covtrack"
        shutil.copytree(ROOT, repo, ignore=IGNORE)
        scenario = repo / "scenarios/base.toml"
        scenario.write_text(scenario.read_text().replace("steps = 60", f"steps = {args.steps}"))
        (repo / "runs").mkdir()
        (repo / "secrets").mkdir(mode=0o700)
        (repo / "secrets/covtrack.key").write_bytes(os.urandom(32).hex().encode())
        (repo / "secrets/covtrack.key").chmod(0o600)
        env = {**os.environ, "COMPOSE_PROJECT_NAME": f"covtrack-bench-{os.getpid()}",
               "COVTRACK_PORT": str(free_port()), "COVTRACK_UID": str(os.getuid()),
               "COVTRACK_GID": str(os.getgid())}
        subprocess.run(COVTRACK + ["run", "scenarios/base.toml", "--centralized", "--run-id",
                                   "central", "--rerun", "off", "--no-progress"], cwd=repo,
                       env=env, check=True, capture_output=True)
        rows: dict[str, list[tuple[float, float]]] = {"containers": [], "local": []}
        try:
            for i in range(args.repeat):
                for mode in ("containers", "local"):
                    run_id = f"{mode}{i}"
                    if mode == "containers":
                        cmd = ["docker-compose", "run", "--rm", "supervisor"]
                        wall = _run(cmd, repo, {**env, "COVTRACK_RUN_ID": run_id})
                        _run(["docker-compose", "down", "-t", "2"], repo, env)
                    else:
                        cmd = COVTRACK + ["run", "scenarios/base.toml", "--run-id", run_id,
                                          "--rerun", "file", "--no-progress"]
                        wall = _run(cmd, repo, env)
                    run = repo / "runs" / run_id
                    diffs = compare_runs(run, repo / "runs/central")
                    assert not diffs, f"{run_id} differs from the centralised run: {diffs[:3]}"
                    rows[mode].append((_median_step_ms(run), wall))
                    print(f"{run_id:12s} median {rows[mode][-1][0]:7.1f} ms/step, "
                          f"command {wall:6.1f} s, = centralised", flush=True)
        finally:
            subprocess.run(["docker-compose", "down", "-v", "-t", "2"], cwd=repo, env=env,
                           capture_output=True, timeout=300)
    med = {mode: statistics.median(ms for ms, _ in r) for mode, r in rows.items()}
    for mode, r in rows.items():
        print(f"{mode:10s} median of runs {med[mode]:7.1f} ms/step, command "
              f"{statistics.median(w for _, w in r):6.1f} s")
    print(f"containers / local: {med['containers'] / med['local']:.2f}")


if __name__ == "__main__":
    main()
