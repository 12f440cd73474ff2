"""A centralised sweep on the local pool and on a local Dask cluster of as many workers, in the
same minutes: cases per second for both and the cluster's overhead.

The sweep is ``--cases`` cases (sensing radii from 2.0 m to 4.0 m times seeds, 10 seeds per
radius when there are enough cases) of the base scenario, ``--steps`` steps each, every case
drawing its plots as ``covtrack sweep`` does (``--no-plots``: none).  Each round runs it on the
local pool of ``--workers`` processes, then on a ``LocalCluster`` of ``--workers`` one-thread
worker processes on 127.0.0.1 started beforehand (its start-up is printed, not counted: a
cluster serves many sweeps), then the other way round (A B B A), and checks that both tables
are the same.  Printed per executor: the median sweep time, cases per second, and the overhead
of the cluster, ``rate(local) / rate(dask) - 1``.

    .venv/bin/python -m benchmarks.bench_sweep [--cases 200] [--steps 60] [--workers 2]
        [--rounds 1] [--no-plots]

About 8 min for the default on two cores; ``--cases 6 --steps 5`` smoke-runs it in ~30 s.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import tempfile
import time
from pathlib import Path

from covtrack.supervisor.study import sweep

ROOT = Path(__file__).resolve().parents[1]


def sweep_file(folder: Path, cases: int, steps: int) -> Path:
    seeds = 10 if cases >= 20 and cases % 10 == 0 else 1
    n = cases // seeds
    radii = ", ".join(repr(round(2.0 + 2.0 * k / max(1, n - 1), 6)) for k in range(n))
    reps = f"\n[replicates]\nseeds = {list(range(seeds))}\n" if seeds > 1 else ""
    path = folder / "bench.toml"
    path.write_text(f"""[sweep]
name = "bench"
base = "{ROOT / 'scenarios' / 'base.toml'}"
steps = {steps}
metric = "sum_dist_to_center"

[vary]
key = "agents.sensing_radius_m"
values = [{radii}]
{reps}""")
    return path


def _table(out: Path) -> str:
    return (out / "bench" / "bench.csv").read_text().replace(str(out), "OUT")


def _once(sw, out: Path, **kwargs) -> tuple[float, str]:
    shutil.rmtree(out, ignore_errors=True)
    t0 = time.perf_counter()
    sweep.run_sweep(sw, out, progress=True, limit=False, **kwargs)
    return time.perf_counter() - t0, _table(out)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--cases", type=int, default=200)
    p.add_argument("--steps", type=int, default=60)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--rounds", type=int, default=1, help="A B B A rounds")
    p.add_argument("--no-plots", action="store_true", help="cases draw no plots")
    args = p.parse_args(argv)
    if args.no_plots:
        os.environ["COVTRACK_PLOTS"] = "off"  # the pool and the cluster's workers inherit it
    from distributed import Client

    from covtrack.supervisor.study.sweep_dask import _local_cluster

    tmp = Path(tempfile.mkdtemp(prefix="bench-sweep-"))
    try:
        sw = sweep.load_sweep(sweep_file(tmp, args.cases, args.steps))
        print(f"{args.cases} cases x {args.steps} steps, {args.workers} workers, plots "
              f"{'off' if args.no_plots else 'on'}", flush=True)
        t0 = time.perf_counter()
        cluster = _local_cluster(args.workers)
        client = Client(cluster)
        print(f"dask LocalCluster start-up: {time.perf_counter() - t0:.1f} s (not counted)",
              flush=True)
        times: dict[str, list[float]] = {"local": [], "dask": []}
        tables = set()
        try:
            for r in range(args.rounds):
                order = ("local", "dask", "dask", "local")
                for name in order:
                    kw = {"workers": args.workers} if name == "local" else {"dask": client}
                    took, table = _once(sw, tmp / name, **kw)
                    times[name].append(took)
                    tables.add(table)
                    print(f"round {r + 1} {name:>5}: {took:.1f} s", flush=True)
        finally:
            client.close()
            cluster.close()
        assert len(tables) == 1, "the local and the Dask tables differ"
        rate = {k: args.cases / statistics.median(v) for k, v in times.items()}
        for k in ("local", "dask"):
            print(f"{k:>5}: {statistics.median(times[k]):7.1f} s  {rate[k]:6.2f} cases/s "
                  f"(median of {len(times[k])})")
        print(f"dask overhead at {args.workers} workers: "
              f"{100 * (rate['local'] / rate['dask'] - 1):+.1f} % (the tables are identical)")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
