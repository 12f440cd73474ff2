"""What the supervisor does with every completed step, in both modes: metrics, the run directory,
the Rerun recording, and at the end the plots and ``summary.json``."""

from __future__ import annotations

import time
from pathlib import Path

from covtrack.common.control.lloyd import Params
from covtrack.common.metrics import View, evaluate
from covtrack.common.scenario.schema import Scenario
from covtrack.supervisor.output.rundir import RunDir, read_metrics, read_steps, summary_params


def metrics_for(params: Params, record: dict) -> dict[str, float]:
    """The registered metrics of one step record (positions p(k), targets o(k), Q(k))."""
    region = tuple(record["rect"]) if record["rect"] is not None else params.area
    view = View(
        positions={a["id"]: tuple(a["pos"]) for a in record["agents"]},
        targets=[tuple(t["pos"]) for t in record["targets"]],
        region=region,
        sensing_radius=params.sensing_radius,
        comm_radius=params.comm_radius,
        method=params.method,
        sigma2=params.sigma2,
    )
    return evaluate(view)


class Recorder:
    def __init__(self, path: Path, sc: Scenario, params: Params, mode: str, *,
                 rerun: str = "file", rerun_url: str | None = None, resume: bool = False):
        self.path, self.sc, self.params, self.mode = Path(path), sc, params, mode
        self.run = RunDir(self.path, sc, resume=resume)
        self.params_summary = summary_params(sc, params)
        self.records: list[dict] = read_steps(self.path) if resume else []
        self.rows: list[dict] = read_metrics(self.path) if resume else []
        self.t0 = time.perf_counter()
        self.sink = _make_sink(self.params_summary, self.path, rerun, rerun_url)
        for record, row in zip(self.records, self.rows, strict=False):  # a resumed run
            self.sink.log_step(record, row)

    def step(self, record: dict, extra: dict, t0: float, t_end: float | None = None) -> dict:
        """Write one completed step.  ``step_wall_ms`` = ``t_end - t0`` (perf_counter() when
        the step began and when its last result came; ``t_end`` defaults to now).  The metrics,
        the file and the Rerun writes are not part of it."""
        t_end = time.perf_counter() if t_end is None else t_end
        row = {"step": record["step"], **metrics_for(self.params, record), **extra,
               "boundary_agents": sum(a["boundary"] for a in record["agents"])}
        row["step_wall_ms"] = (t_end - t0) * 1e3
        self.run.append(record, row)
        self.sink.log_step(record, row)
        self.records.append(record)
        self.rows.append(row)
        return row

    def finish(self, outcome: str, extra: dict | None = None) -> dict:
        self.sink.close()
        plots = _write_plots(self.path, self.records, self.rows, self.params_summary)
        last = self.rows[-1] if self.rows else {}
        summary = {
            "mode": self.mode, "outcome": outcome, "params": self.params_summary,
            "faults": None, "steps_completed": len(self.rows),
            "wall_time_s": time.perf_counter() - self.t0,
            "final": {k: v for k, v in last.items() if k != "step"},
            "totals": _totals(self.rows), "plots": [p.name for p in plots],
            "warnings": (["sensing radius reduced to r/2 = "
                          f"{self.params.sensing_radius} m (r < 2s)"]
                         if self.params.sensing_reduced else []),
            **(extra or {}),
        }
        self.run.finish(summary)
        return summary


def _totals(rows: list[dict]) -> dict:
    keys = [k for k in (rows[0] if rows else {}) if k.startswith("msgs_") or k == "rects_sent"]
    return {k: sum(int(r.get(k, 0)) for r in rows) for k in keys}


def _make_sink(params: dict, path: Path, mode: str, url: str | None):
    from covtrack.supervisor.output.rerun_sink import RerunSink

    return RerunSink(params, mode=mode, path=path / "recording.rrd", connect_url=url)


def _write_plots(path: Path, records, rows, params):
    from covtrack.supervisor.output.plots import write_plots

    if not records:
        return []
    return write_plots(path, records, rows, params)
