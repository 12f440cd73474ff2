"""Tidy tables of a run: typed metrics rows and the long positions table (``positions.csv``).

``metrics.csv`` holds one row per step; its columns are typed here (``column_type``): counts
and message counters are integers, ``connected`` a boolean (written ``true`` / ``false``, which
``pandas.read_csv`` types as ``bool``), the rest floats (an empty cell when undefined: nan in
memory, NaN in pandas).  ``positions.csv`` is the long ("tidy") table of
``steps.jsonl``: one row per (step, robot), agents first, each sorted by id, with the columns of
``POSITION_COLUMNS``; a target leaves the agent-only cells empty.  ``covered`` says whether a
target is within s of some agent (``common.metrics.targets_covered``, the same test as the
``targets_covered`` column).  Both files are written by ``rundir.RunDir``, read back with
``parse_cell`` (``readers``) and documented in docs/outputs.md.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Iterable, Iterator

from covtrack.common.metrics import View, targets_covered

# and rects_*, msgs_*
INT_COLUMNS = frozenset({"step", "targets_covered", "boundary_agents", "tree_components"})
BOOL_COLUMNS = frozenset({"connected"})
POSITION_COLUMNS = ("step", "kind", "id", "x", "y", "centroid_x", "centroid_y", "goal_x",
                    "goal_y", "boundary", "n_voronoi", "n_mst", "heading", "covered")
POSITION_TYPES = {"step": int, "kind": str, "id": int, "boundary": bool, "n_voronoi": int,
                  "n_mst": int, "covered": bool}  # every other column: float


def column_type(name: str) -> type:
    """The type of a metrics.csv column: int (``step``, counts, counters), bool or float."""
    if name in INT_COLUMNS or name.startswith(("rects_", "msgs_")):
        return int
    return bool if name in BOOL_COLUMNS else float


def typed(row: dict) -> dict:
    """A metrics row with each value of its column's type (an undefined count stays nan)."""
    out = {}
    for k, v in row.items():
        kind = column_type(k)
        if kind is float or (isinstance(v, float) and not math.isfinite(v)):
            out[k] = float(v)
        else:
            out[k] = kind(v) if kind is bool else int(round(v))
    return out


def strict_json(obj):
    """``obj`` with every float that is not finite (nan, inf) as None: ``json.dumps`` of it
    with ``allow_nan=False`` is strict JSON, which every JSON reader takes (NaN is not JSON)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: strict_json(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [strict_json(v) for v in obj]
    return obj


def cell(v) -> str:
    """A CSV cell: ``true`` / ``false``, an integer, a float, empty for a missing value (None
    or nan); ``inf`` / ``-inf`` as such."""
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float) and not math.isfinite(v):
        return "" if math.isnan(v) else ("inf" if v > 0 else "-inf")
    return str(v) if isinstance(v, int | str) else repr(float(v))


def csv_line(cells: Iterable) -> str:
    buf = io.StringIO()
    csv.writer(buf).writerow([cell(c) for c in cells])
    return buf.getvalue()


def parse_cell(text: str):
    """The value of a cell this module wrote: bool, int, float, None (empty); ValueError else.
    An older run's ``12.0`` stays a float, its ``nan`` a float nan."""
    if text == "":
        return None
    if text in ("true", "false"):
        return text == "true"
    try:
        return int(text)
    except ValueError:
        return float(text)


def covered_flags(record: dict, params: dict) -> list[bool]:
    """Per target of ``record``, in order: within s of some agent (as ``targets_covered``)."""
    pos = {a["id"]: tuple(a["pos"]) for a in record["agents"]}
    s, r = float(params["sensing_radius_m"]), float(params["comm_radius_m"])
    method, sigma2 = str(params["method"]), float(params["density_sigma2"])
    return [targets_covered(View(pos, [tuple(t["pos"])], None, s, r, method, sigma2)) == 1.0
            for t in record["targets"]]


def position_rows(record: dict, params: dict) -> Iterator[dict]:
    """The positions.csv rows of one step record (``params``: summary.json's ``params``)."""
    k = record["step"]
    for a in sorted(record["agents"], key=lambda a: a["id"]):
        (x, y), (cx, cy), (gx, gy) = a["pos"], a["centroid"], a["goal"]
        yield {"step": k, "kind": "agent", "id": a["id"], "x": x, "y": y, "centroid_x": cx,
               "centroid_y": cy, "goal_x": gx, "goal_y": gy, "boundary": bool(a["boundary"]),
               "n_voronoi": len(a["voronoi"]), "n_mst": len(a["mst"]),
               "heading": a.get("heading"), "covered": None}
    targets = sorted(record["targets"], key=lambda t: t["id"])
    flags = covered_flags({**record, "targets": targets}, params)
    for t, flag in zip(targets, flags, strict=True):
        (x, y) = t["pos"]
        yield {**dict.fromkeys(POSITION_COLUMNS), "step": k, "kind": "target", "id": t["id"],
               "x": x, "y": y, "covered": flag}


def position_lines(record: dict, params: dict) -> str:
    """The CSV text of one step's positions rows (whole lines)."""
    return "".join(csv_line(r[c] for c in POSITION_COLUMNS)
                   for r in position_rows(record, params))
