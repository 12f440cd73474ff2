"""The step-time targets as ratios: the distributed step of this code against a reference
revision, alternated in the same minutes on this machine.

The targets were set as times on the machine the reference revision was measured on (N = 100:
1710 ms/step "now", <= 400 the target; base: 32-44 ms "now", <= 15). Machines of this kind
differ by up to 2.5x in CPU speed (`bench_core --against`), so an absolute time says as much
about the machine as about the code. This benchmark runs the reference revision (59d6cf3, the
code before the radio medium of d9501c1) and this checkout, each as ``covtrack run`` in its own
subprocess (the old tree unpacked with ``git archive``, as ``bench_core --against`` does), in
the order A B B A per size, with ``--no-low-latency --rerun off``; it prints per size the medians
of ``step_wall_ms`` (steps 1 on) and ``startup_s``, the ratio now/then, and that ratio applied
to the reference's own "now" figure (what this code would take on that machine if the
ratio held there), beside the target. The projection is a ratio times a figure of another
machine, not a measurement of it.

    .venv/bin/python -m benchmarks.bench_baseline [--sizes 6,100] [--rounds 1] [--rev 59d6cf3]

About 6 min for the default (N = 100 of the reference revision spawns 114 interpreters with
numpy and scipy: ~1 min of start-up and ~4 s per step on a slow VM).
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from benchmarks.bench_scale import scenario
from benchmarks.core_ab import tree_env, unpack
from covtrack.supervisor.output.rundir import read_metrics

ROOT = Path(__file__).resolve().parents[1]
BASELINE = "59d6cf3"
STEPS = {6: 40, 16: 30, 50: 15, 100: 10, 200: 8}
# The reference's "now" column (its machine, its code) and the targets: ms/step and start-up s.
ISSUE = {6: {"ms": (32.0, 44.0), "ms_target": 15.0},
         100: {"ms": (1710.0, 1710.0), "ms_target": 400.0, "startup": 35.0,
               "startup_target": 5.0}}
# The old tree's Zenoh lease: with the default 1 s, its supervisor's session expired while 114
# interpreters imported numpy and scipy on two cores, and the agents left at step 0. This code
# keeps the default (its keep-alives are then 10x as frequent: a handicap, if anything).
OLD_LEASE_MS = 10_000
TRIES = 3
T0 = time.perf_counter()


def say(text: str) -> None:
    print(f"[{time.perf_counter() - T0:7.1f} s] {text}", flush=True)


def scenario_file(n: int, tmp: Path, lease_ms: int | None = None) -> Path:
    """The swarm-scale scenario of ``n`` agents, written with only the keys both trees read;
    with ``lease_ms``, a Zenoh lease other than the default 1 s."""
    sc = scenario(n, STEPS.get(n, 10))
    f, m = sc.targets.formation, sc.targets.motion
    positions = ", ".join(f"[{x!r}, {y!r}]" for x, y in sc.agents.positions)
    path = tmp / f"n{n}{'' if lease_ms is None else f'-lease{lease_ms}'}.toml"
    path.write_text(
        f'[run]\nname = "n{n}"\nsteps = {sc.run.steps}\nseed = {sc.run.seed}\n\n'
        f"[agents]\npositions = [{positions}]\n"
        f"sensing_radius_m = {sc.agents.sensing_radius_m!r}\n"
        f"comm_radius_m = {sc.agents.comm_radius_m!r}\n\n"
        f'[tracking]\nmethod = "{sc.tracking.method}"\n\n'
        f'[targets.formation]\nkind = "{f.kind}"\nrows = {f.rows}\ncols = {f.cols}\n'
        f"spacing_m = {f.spacing_m!r}\ncenter = [{f.center[0]!r}, {f.center[1]!r}]\n\n"
        f'[targets.motion]\nkind = "{m.kind}"\n'
        f"velocity_m_per_step = [{m.velocity_m_per_step[0]!r}, {m.velocity_m_per_step[1]!r}]\n"
        + ("" if lease_ms is None else f"\n[faults]\nlease_ms = {lease_ms}\n"))
    return path


def patience(src: Path) -> None:
    """Let the old tree wait 600 s for its processes, not 60: its 114 spawned interpreters
    took more than 60 s to start on a slow VM (35 s on the reference machine), and the run then
    gave up at step 0. Only that constant changes; nothing a step does. A tree without that
    line (its start-up timeout defined elsewhere, its robots forked) is left as it is."""
    barrier = src / "common" / "protocol" / "barrier.py"
    text = barrier.read_text()
    if "    startup_s: float = 60.0\n" not in text:
        print(f"{barrier}: no 'startup_s: float = 60.0' line; its start-up timeout unchanged")
        return
    barrier.write_text(text.replace("startup_s: float = 60.0\n", "startup_s: float = 600.0\n"))


def one_run(label: str, pythonpath: str | None, scen: Path, out: Path) -> dict:
    env = tree_env(pythonpath, COVTRACK_PLOTS="off")
    run_id = f"{label}-{int(time.time() * 1000) % 10**8}"
    cmd = [sys.executable, "-m", "covtrack", "run", str(scen), "--out", str(out), "--run-id",
           run_id, "--rerun", "off", "--no-progress", "--no-low-latency"]
    res = subprocess.run(cmd, env=env, cwd=out, capture_output=True, text=True)
    if res.returncode != 0:
        return {"failed": res.stderr.strip().splitlines()[-1][:300]}
    summary = json.loads((out / run_id / "summary.json").read_text())
    rows = read_metrics(out / run_id)
    return {"ms": statistics.median(r["step_wall_ms"] for r in rows[1:]),
            "startup": summary["startup_s"],
            "beacons": statistics.mean(r["msgs_AgentPos"] for r in rows[1:])}


def _tries(label: str, n: int, pythonpath: str | None, scen: Path, tmp: Path) -> dict:
    """One run that completed, trying up to TRIES times (the old tree at N = 100 aborts now
    and then on a slow VM: its agents see the supervisor's liveliness token vanish)."""
    for attempt in range(1, TRIES + 1):
        r = one_run(f"{label}{n}", pythonpath, scen, tmp)
        if "failed" not in r:
            return r
        say(f"N = {n}: {label} run {attempt} of {TRIES} failed: {r['failed']}")
    raise SystemExit(f"N = {n}: no {label} run completed in {TRIES} tries")


def size(n: int, pkg: Path, tmp: Path, rounds: int) -> dict:
    scen = {"then": scenario_file(n, tmp, OLD_LEASE_MS), "now": scenario_file(n, tmp)}
    got: dict[str, list[dict]] = {"then": [], "now": []}
    for _ in range(rounds):
        for label in ("then", "now", "now", "then"):
            r = _tries(label, n, str(pkg) if label == "then" else None, scen[label], tmp)
            got[label].append(r)
            say(f"N = {n}: {label} {r['ms']:.1f} ms/step, start-up {r['startup']:.2f} s, "
                f"{r['beacons']:.0f} AgentPos/step")
    return {k: {f: statistics.median(r[f] for r in v) for f in ("ms", "startup", "beacons")}
            for k, v in got.items()}


def table(results: dict[int, dict], rev: str) -> list[str]:
    rows = [f"| N | {rev} ms/step | this code ms/step | now/then | issue's \"now\" ms | "
            "projected ms | target ms | start-up then → now s | projected start-up s | "
            "AgentPos/step then → now |",
            "|---|---|---|---|---|---|---|---|---|---|"]
    for n, r in results.items():
        ratio = r["now"]["ms"] / r["then"]["ms"]
        issue = ISSUE.get(n, {})
        lo, hi = issue.get("ms", (float("nan"),) * 2)
        s_ratio = r["now"]["startup"] / r["then"]["startup"]
        s_proj = (f"{s_ratio * issue['startup']:.2f} (target {issue['startup_target']:g})"
                  if "startup" in issue else "–")
        now_txt = f"{lo:g}" if lo == hi else f"{lo:g}–{hi:g}"
        proj = f"{ratio * lo:.0f}" if lo == hi else f"{ratio * lo:.0f}–{ratio * hi:.0f}"
        rows.append(f"| {n} | {r['then']['ms']:.1f} | {r['now']['ms']:.1f} | {ratio:.3f} | "
                    f"{now_txt} | {proj} | {issue.get('ms_target', float('nan')):g} | "
                    f"{r['then']['startup']:.2f} → {r['now']['startup']:.2f} | {s_proj} | "
                    f"{r['then']['beacons']:.0f} → {r['now']['beacons']:.0f} |")
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", default="6,100", help="agent counts, comma-separated")
    ap.add_argument("--rounds", type=int, default=1, help="ABBA rounds per size")
    ap.add_argument("--rev", default=BASELINE, help="the revision to compare against")
    args = ap.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]
    with tempfile.TemporaryDirectory(prefix="covtrack-baseline-") as tmp:
        pkg = unpack(args.rev, Path(tmp))
        patience(Path(tmp) / "src")
        results = {n: size(n, pkg, Path(tmp), args.rounds) for n in sizes}
    print(f"\n### Distributed step against {args.rev} (medians of {2 * args.rounds} runs each, "
          "ABBA, the same minutes)\n")
    print("\n".join(table(results, args.rev)))


if __name__ == "__main__":
    main()
