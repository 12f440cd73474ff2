"""Compare two run directories step by step: ``covtrack compare RUN_A RUN_B``.

Equal means: the same steps; at every step the same agents and targets, positions, goals and
centroids within ``tol`` (1e-9 m by default), and identical MST edges, Voronoi and tree
neighbour sets and boundary flags; in the network information model also the targets each
agent knew and heard and the Q(k) it knew.  ``parameter_differences`` lists the keys of the two
runs' ``scenario.toml`` that differ (``run.name`` aside): information printed first, never part
of "equal" (a faulty distributed run and its centralised reference differ in ``faults.*`` and
still compare equal).
"""

from __future__ import annotations

import math
from pathlib import Path

from covtrack.common.scenario.schema import ScenarioError
from covtrack.common.scenario.tables import read_toml
from covtrack.supervisor.output.rundir import read_steps

VECTORS = ("pos", "goal", "centroid")
SETS = ("voronoi", "mst", "boundary")
KNOWLEDGE = ("known_targets", "heard_targets", "rect")  # network information model only


def _close(a, b, tol: float) -> bool:
    return len(a) == len(b) and all(math.isclose(x, y, rel_tol=0, abs_tol=tol)
                                    for x, y in zip(a, b, strict=True))


def compare_records(a: dict, b: dict, tol: float) -> list[str]:
    k = a["step"]
    diffs = []
    if a["mst_edges"] != b["mst_edges"]:
        diffs.append(f"step {k}: MST edges differ: {a['mst_edges']} vs {b['mst_edges']}")
    ta = {t["id"]: t["pos"] for t in a["targets"]}
    tb = {t["id"]: t["pos"] for t in b["targets"]}
    if ta.keys() != tb.keys() or any(not _close(ta[i], tb[i], tol) for i in ta):
        diffs.append(f"step {k}: target positions differ")
    aa = {x["id"]: x for x in a["agents"]}
    bb = {x["id"]: x for x in b["agents"]}
    if aa.keys() != bb.keys():
        return [*diffs, f"step {k}: agent ids differ: {sorted(aa)} vs {sorted(bb)}"]
    for i in sorted(aa):
        diffs += [f"step {k}: agent {i} {key} {aa[i].get(key)} vs {bb[i].get(key)}"
                  for key in (*VECTORS, *SETS, *KNOWLEDGE) if not _same(aa[i], bb[i], key, tol)]
    return diffs


def _same(a: dict, b: dict, key: str, tol: float) -> bool:
    """Agent entries ``a`` and ``b`` agree on ``key`` (the KNOWLEDGE keys may be absent)."""
    if key in SETS:
        return a[key] == b[key]
    if key in KNOWLEDGE and (key not in a or key not in b):
        return (key in a) == (key in b)
    return _close(a[key], b[key], tol)


def compare_runs(run_a: Path, run_b: Path, tol: float = 1e-9) -> list[str]:
    """Differences between two run directories (empty list: equal).  A record without the keys
    compared is a ``ScenarioError`` naming both files and the line."""
    sa, sb = read_steps(Path(run_a)), read_steps(Path(run_b))
    diffs = []
    if len(sa) != len(sb):
        diffs.append(f"number of steps differs: {len(sa)} vs {len(sb)}")
    for n, (a, b) in enumerate(zip(sa, sb, strict=False), 1):
        try:
            diffs.extend(compare_records(a, b, tol))
        except (KeyError, TypeError, IndexError) as exc:
            files = f"{Path(run_a) / 'steps.jsonl'} or {Path(run_b) / 'steps.jsonl'}"
            raise ScenarioError(f"{files}: line {n}: not a complete step record "
                                f"({type(exc).__name__}: {exc})") from None
    return diffs


def _flat(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def _short(v, width: int = 40) -> str:
    text = "(unset)" if v is None else repr(v)
    return text if len(text) <= width else text[: width - 3] + "..."


def parameter_differences(run_a: Path, run_b: Path) -> list[str]:
    """``key: A vs B`` for every scenario key the two runs' scenario.toml set differently
    (``run.name`` aside); a run without a readable scenario.toml gives one line saying so."""
    try:
        a, b = (_flat(read_toml(Path(r) / "scenario.toml")) for r in (run_a, run_b))
    except ScenarioError as exc:
        return [f"parameters not compared: {exc}"]
    keys = sorted(k for k in a.keys() | b.keys() if a.get(k) != b.get(k) and k != "run.name")
    return [f"{k}: {_short(a.get(k))} vs {_short(b.get(k))}" for k in keys]
