"""Swarm scale: step time, start-up, memory and messages against the number of agents.

    .venv/bin/python -m benchmarks.bench_scale [--sizes 6,16,50,100] [--big] [--no-ab]

Boundaries, a square block of agents 2.5 m apart behind the 3 x 4 formation (as
``bench_distributed``'s n16 / n50; N = 6 is ``scenarios/base.toml``), s = 3 m, r = 6 m.  Each
size runs distributed (real processes over Zenoh, forked by the fork server: the default) and
centralised, and the two are compared (``covtrack compare``: positions within 1e-9, the same
MST and Voronoi sets).  ``--big`` adds N = 200 for 10 steps.  Unless ``--no-ab``, each size
up to 100 also runs with ``COVTRACK_LAUNCHER=spawn`` (every process a new interpreter) for a
few steps, right after the fork run: spawn against fork, start-up and PSS measured in the same
minutes.

Printed: distributed and centralised median ms/step (step 0, the start-up, left out), their
ratio, start-up (spawn -> every process live, ``summary.json``'s ``startup_s``), the PSS summed
over the run's processes (``/proc/PID/smaps_rollup``, taken during step 2: the supervisor,
this process, and every process it started), the CPU time of those processes per step
(``/proc/PID/stat``, from the start of step 2 to the start of the last step; with the cores it
kept busy: steadier than the step time on a noisy machine), messages per step by kind
(``metrics.csv``), and the GHS messages against 5 N log2 N + 2 E of the full disk graph (E:
pairs within r, mean over the steps).  ``--figure`` writes the log-log plot of ms/step against
N for both runners with N log N guide lines (docs/figures/scale.png).  Numbers depend on the
load: say ``uptime``.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import statistics
import tempfile
import time
from pathlib import Path

from benchmarks.bench_distributed import crowd
from covtrack.common.control.lloyd import Params
from covtrack.common.scenario.schema import load
from covtrack.supervisor.output.compare import compare_runs
from covtrack.supervisor.output.rundir import read_metrics, read_steps
from covtrack.supervisor.run import launch
from covtrack.supervisor.run.central import run_centralized
from covtrack.supervisor.run.distributed import Timeouts
from tests.support.hooks import during_steps
from tests.support.system import beacon_pairs

STEPS = {6: 40, 16: 30, 50: 20, 100: 15, 200: 10}
AB_STEPS = 4  # the spawn runs: start-up and PSS only
TICK = os.sysconf("SC_CLK_TCK")
T0 = time.perf_counter()


def say(text: str) -> None:
    print(f"[{time.perf_counter() - T0:7.1f} s] {text}", flush=True)


def scenario(n: int, steps: int):
    sc = load("scenarios/base.toml") if n == 6 else crowd(n, steps)
    agents = dataclasses.replace(sc.agents, sensing_radius_m=3.0, comm_radius_m=6.0)
    return dataclasses.replace(sc, agents=agents, run=dataclasses.replace(sc.run, steps=steps))


def stat_fields(path: str) -> list[bytes]:
    """The fields of a ``/proc/.../stat`` file after the command name (state first)."""
    raw = Path(path).read_bytes()
    return raw[raw.rindex(b")") + 2:].split()


def stat_cpu_s(fields: list[bytes]) -> float:
    """User + system CPU time [s] in ``stat_fields``' result."""
    return (int(fields[11]) + int(fields[12])) / TICK


def descendants(root: int) -> list[int]:
    """``root`` and every process below it (by parent pid, from /proc)."""
    parent = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                parent[int(entry)] = int(stat_fields(f"/proc/{entry}/stat")[1])
            except OSError:
                continue
    out, todo = [root], [root]
    while todo:
        me = todo.pop()
        kids = [p for p, pp in parent.items() if pp == me]
        out += kids
        todo += kids
    return out


def pss_mb(pids: list[int]) -> tuple[float, int]:
    """Summed PSS [MB] of ``pids`` and how many were read."""
    total, n = 0, 0
    for pid in pids:
        try:
            for line in Path(f"/proc/{pid}/smaps_rollup").read_text().splitlines():
                if line.startswith("Pss:"):
                    total += int(line.split()[1])
                    n += 1
        except OSError:
            continue
    return total / 1024, n


def cpu_s(pids: list[int]) -> float:
    """Summed user + system CPU time [s] of ``pids`` (those that are gone count 0)."""
    total = 0.0
    for pid in pids:
        try:
            total += stat_cpu_s(stat_fields(f"/proc/{pid}/stat"))
        except OSError:
            continue
    return total


def distributed(sc, tmp: Path, launcher: str) -> dict:
    """One distributed run with ``COVTRACK_LAUNCHER=launcher``: times, PSS, messages."""
    os.environ["COVTRACK_LAUNCHER"] = launcher
    run_id = f"scale-{sc.n_agents}-{launcher}-{int(time.time() * 1000) % 10**8}"
    sample: list[tuple[float, int]] = []
    cpu: list[tuple[int, float, float]] = []  # (step, wall s, CPU s) as steps 2 and last start

    def during(k: int, _run) -> None:
        if k == 2:
            sample.append(pss_mb(descendants(os.getpid())))
        if k in (2, sc.run.steps - 1):
            cpu.append((k, time.monotonic(), cpu_s(descendants(os.getpid()))))

    out = tmp / run_id
    try:
        with during_steps(during):
            summary = launch.run_distributed(sc, out, run_id, rerun="off", progress=True,
                                             timeouts=Timeouts(startup_s=300, step_s=300))
    finally:
        os.environ.pop("COVTRACK_LAUNCHER")
    rows = read_metrics(out) if summary["outcome"] == "completed" else []
    kinds = [k for k in (rows or [{}])[0] if k.startswith("msgs_") and rows[0][k] >= 0]
    return {"out": out, "outcome": summary["outcome"], "startup": summary["startup_s"],
            "med": statistics.median(r["step_wall_ms"] for r in rows[1:]) if rows else math.nan,
            "msgs": {k[5:]: statistics.mean(r[k] for r in rows[1:]) for k in kinds},
            "pss": sample[0] if sample else (math.nan, 0), "processes": summary["processes"],
            "cpu": _per_step(cpu)}


def _per_step(cpu: list[tuple[int, float, float]]) -> tuple[float, float]:
    """(CPU ms per step, cores busy) between the two samples; NaN without both."""
    if len(cpu) != 2 or cpu[1][0] <= cpu[0][0]:
        return math.nan, math.nan
    (k0, t0, c0), (k1, t1, c1) = cpu
    return 1e3 * (c1 - c0) / (k1 - k0), (c1 - c0) / (t1 - t0)


def case(n: int, steps: int, tmp: Path, ab: bool, spawn_first: bool = False) -> dict:
    """One size: fork (all steps), spawn (``AB_STEPS``, in the order given), centralised."""
    sc = scenario(n, steps)
    runs: dict[str, dict | None] = {"fork": None, "spawn": None}
    order = ["spawn", "fork"] if spawn_first else ["fork", "spawn"]
    for launcher in order if ab else ["fork"]:
        k = steps if launcher == "fork" else AB_STEPS
        say(f"N = {n}: {sc.n_agents + sc.n_targets + 2} processes, {k} steps, {launcher} ...")
        r = runs[launcher] = distributed(scenario(n, k), tmp, launcher)
        say(f"N = {n}: {launcher} run {r['outcome']}, start-up {r['startup']:.2f} s, "
            f"{r['med']:.0f} ms/step")
    fork, spawn = runs["fork"], runs["spawn"]
    say(f"N = {n}: centralised ...")
    run_centralized(sc, tmp / f"c{n}", rerun="off", progress=False)
    cms = statistics.median(r["step_wall_ms"] for r in read_metrics(tmp / f"c{n}")[1:])
    equal = compare_runs(fork["out"], tmp / f"c{n}") == []
    par = Params.from_scenario(sc)
    pairs = statistics.mean(beacon_pairs(rec, par) for rec in read_steps(tmp / f"c{n}"))
    say(f"N = {n}: centralised {cms:.2f} ms/step; equal: {equal}")
    return {"n": n, "steps": steps, "fork": fork, "spawn": spawn, "c_med": cms,
            "equal": equal, "edges": pairs / 2}


def ghs_bound(n: int, edges: float) -> float:
    return 5 * n * math.log2(n) + 2 * edges


def print_tables(rows: list[dict]) -> None:
    print("\n| agents | processes | = centralised | distributed ms/step | centralised ms/step "
          "| ratio | start-up s | summed PSS GB (processes) | CPU ms/step (cores busy) "
          "| Ghs msgs/step | 5N log2 N + 2E |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        f = r["fork"]
        print(f"| {r['n']} | {f['processes'] + 1} | {'yes' if r['equal'] else 'NO'} | "
              f"{f['med']:.0f} | {r['c_med']:.2f} | {f['med'] / r['c_med']:.0f}x | "
              f"{f['startup']:.2f} | {f['pss'][0] / 1024:.2f} ({f['pss'][1]}) | "
              f"{f['cpu'][0]:.0f} ({f['cpu'][1]:.2f}) | "
              f"{f['msgs'].get('Ghs', 0):.0f} | {ghs_bound(r['n'], r['edges']):.0f} |")
    kinds = sorted({k for r in rows for k in r["fork"]["msgs"]})
    print("\nMessages per step (mean over steps 1..), by kind:\n")
    print("| agents | " + " | ".join(kinds) + " |")
    print("|---|" + "---|" * len(kinds))
    for r in rows:
        print(f"| {r['n']} | " + " | ".join(f"{r['fork']['msgs'].get(k, 0):.0f}"
                                           for k in kinds) + " |")
    ab = [r for r in rows if r["spawn"] is not None]
    if ab:
        print("\nLauncher, before (spawn) / after (fork), the same minutes:\n")
        print("| agents | outcome spawn | start-up s spawn | start-up s fork | fork / spawn "
              "| PSS GB spawn | PSS GB fork | fork / spawn |")
        print("|---|---|---|---|---|---|---|---|")
        for r in ab:
            s, f = r["spawn"], r["fork"]
            print(f"| {r['n']} | {s['outcome']} | {s['startup']:.2f} | {f['startup']:.2f} | "
                  f"{f['startup'] / s['startup']:.2f} | {s['pss'][0] / 1024:.2f} | "
                  f"{f['pss'][0] / 1024:.2f} | {f['pss'][0] / s['pss'][0]:.2f} |")


def figure(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ns = [r["n"] for r in rows]
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    for label, ys, style in (("distributed (processes over Zenoh)",
                              [r["fork"]["med"] for r in rows], "o-C0"),
                             ("centralised", [r["c_med"] for r in rows], "s-C1")):
        ax.plot(ns, ys, style, label=label)
        # the N log N guide through the smallest N's point
        grid = [ns[0] * (ns[-1] / ns[0]) ** (i / 40) for i in range(41)]
        scale = ys[0] / (ns[0] * math.log(ns[0]))
        ax.plot(grid, [scale * x * math.log(x) for x in grid], ":", color=style[-2:],
                label=f"N log N through {label.split()[0]} N = {ns[0]}")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("agents N")
    ax.set_ylabel("median ms per step")
    ax.set_title("Step time against N (boundaries, s = 3 m, r = 6 m)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    say(f"figure: {path}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="6,16,50,100", help="agent counts, comma-separated")
    ap.add_argument("--big", action="store_true", help="add N = 200 (10 steps)")
    ap.add_argument("--no-ab", action="store_true", help="no spawn runs (launcher before)")
    ap.add_argument("--figure", default=None, help="write the log-log figure here")
    args = ap.parse_args()
    sizes = [int(x) for x in args.sizes.split(",")] + ([200] if args.big else [])
    say(f"load: {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} {os.getloadavg()[2]:.2f}")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for i, n in enumerate(sizes):  # the launchers' order alternates (ABBA)
            rows.append(case(n, STEPS.get(n, 10), Path(tmp), not args.no_ab and n <= 100,
                             spawn_first=i % 2 == 1))
    say(f"load: {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} {os.getloadavg()[2]:.2f}")
    print_tables(rows)
    if args.figure:
        figure(rows, Path(args.figure))


if __name__ == "__main__":
    main()
