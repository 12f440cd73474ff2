"""The sweep's table as data: its column types, the Parquet copy, and the pandas DataFrame.

``<name>.csv`` (``sweep_outputs.columns``: one row per case and seed) is the table; a sweep of
at least ``PARQUET_ROWS`` rows also gets ``<name>.parquet`` with the same rows and typed
columns (needs pyarrow, of the ``dask`` extra: without it the CSV alone is written and
sweep.json's ``table_parquet`` is null).  ``read_table(SWEEP_DIR)`` gives the table as a
DataFrame (pandas), typed as ``column_types`` says, from the CSV: the same for every executor,
since the table holds no executor, worker or attempt (sweep.json does).
"""

from __future__ import annotations

import json
from pathlib import Path

PARQUET_ROWS = 1000
FLOAT = ("final_cost_H", "final_sum_dist_to_center", "final_mean_dist_to_center")
INT = ("final_targets_covered", "n_targets", "steps_to_settle", "steps_to_cover_all",
       "replicate", "seed")
TEXT = ("case", "outcome", "run_dir")


def kind_of(values) -> str:
    """"int", "float" or "str": the type of a varied key's column, from its values."""
    if all(isinstance(v, str) for v in values):
        return "str"
    if all(isinstance(v, int) and not isinstance(v, bool) for v in values):
        return "int"
    return "float"


def column_types(cols: tuple[str, ...], key_values: dict[str, list]) -> dict[str, str]:
    """Each column's kind: "str", "int", "float" or "bool" (``key_values``: each varied key's
    values; ``value`` takes the key's kind with one key, "str" in a grid: "0.2, 2.5")."""
    out = {}
    for c in cols:
        if c in key_values:
            out[c] = kind_of(key_values[c])
        elif c == "value":
            out[c] = kind_of(next(iter(key_values.values()))) if len(key_values) == 1 \
                else "str"
        elif c == "final_connected":
            out[c] = "bool"
        else:
            out[c] = "float" if c in FLOAT else "int" if c in INT else "str"
    return out


def _typed(v, kind: str):
    if v is None or v == "":
        return None
    return {"int": int, "float": float, "bool": bool, "str": str}[kind](v)


def write_parquet(path: Path, cols: tuple[str, ...], rows: list[dict],
                  types: dict[str, str]) -> bool:
    """``rows`` as a Parquet file with typed columns; False (nothing written) without
    pyarrow."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return False
    arrow = {"int": pa.int64(), "float": pa.float64(), "bool": pa.bool_(), "str": pa.string()}
    table = pa.table({c: pa.array([_typed(r.get(c), types[c]) for r in rows],
                                  type=arrow[types[c]]) for c in cols})
    pq.write_table(table, path)
    return True


def _parse(text: str, kind: str):
    if text == "":
        return None
    if kind == "bool":
        return text == "true"
    return {"int": int, "float": float, "str": str}[kind](text)


def _load(sweep_dir: Path) -> tuple[list[str], dict[str, str], list[dict]]:
    """(columns, their kinds, rows with each cell typed: None where empty) of the table."""
    from covtrack.supervisor.study.sweep_outputs import read_csv

    meta = json.loads((sweep_dir / "sweep.json").read_text(encoding="utf-8"))
    with open(sweep_dir / meta["table"], encoding="utf-8") as f:
        cols = f.readline().rstrip("\r\n").split(",")
    key_values = {k: [c["values"][k] for c in meta["cases"]] for k in meta["keys"]}
    types = column_types(tuple(cols), key_values)
    rows = [{c: _parse(r[c], types[c]) for c in cols} for r in read_csv(sweep_dir /
                                                                        meta["table"])]
    return cols, types, rows


def read_rows(sweep_dir: str | Path) -> list[dict]:
    """The sweep table's rows, each cell typed (None where empty)."""
    return _load(Path(sweep_dir))[2]


def read_table(sweep_dir: str | Path):
    """The sweep's table as a pandas DataFrame: float64 metrics, nullable ``Int64`` counts,
    settle and cover times, replicate and seed, nullable ``boolean`` ``final_connected``,
    the varied keys as their values' type (``Int64``, float64 or str), str elsewhere."""
    import pandas as pd

    cols, types, rows = _load(Path(sweep_dir))
    pandas_type = {"int": "Int64", "float": "float64", "bool": "boolean", "str": "str"}
    frame = pd.DataFrame(rows, columns=cols)
    return frame.astype({c: pandas_type[types[c]] for c in cols})
