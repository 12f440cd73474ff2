"""Regenerate the golden regression of the base scenario: tests/golden/base_steps.jsonl.

Run from the repository root:

    .venv/bin/python -m tests.golden_regen

It runs ``scenarios/base.toml`` through the centralised simulator (``common.centralized``) for
all its steps and writes one JSON line per step: positions p_i(k), goals p_i(k+1), centroids C_i,
Voronoi neighbour sets, boundary agents, Q(k) and the MST edges.  ``tests/test_centralized.py``
recomputes the same records and compares them with the file at 1e-9.  Regenerate only after a
change that is *meant* to alter the numbers, and say why in the commit message.
"""

from __future__ import annotations

import json
from pathlib import Path

from covtrack.common.centralized import initial_state, simulate_step
from covtrack.common.control.lloyd import Params
from covtrack.common.scenario.schema import load

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "base.toml"
GOLDEN = ROOT / "tests" / "golden" / "base_steps.jsonl"


def golden_record(record: dict) -> dict:
    """The part of a ``steps.jsonl`` record the golden file keeps (agents sorted by id)."""
    agents = sorted(record["agents"], key=lambda a: a["id"])
    return {
        "step": record["step"],
        "ids": [a["id"] for a in agents],
        "positions": [a["pos"] for a in agents],
        "goals": [a["goal"] for a in agents],
        "centroids": [a["centroid"] for a in agents],
        "voronoi": [a["voronoi"] for a in agents],
        "boundary": [a["id"] for a in agents if a["boundary"]],
        "targets": [t["pos"] for t in record["targets"]],
        "rect": record["rect"],
        "mst_edges": record["mst_edges"],
    }


def base_records(path: Path = SCENARIO) -> list[dict]:
    """Golden records of every step of the scenario, from the centralised simulator."""
    sc = load(path)
    params = Params.from_scenario(sc)
    state = initial_state(sc)
    out = []
    for _ in range(sc.run.steps):
        record, state = simulate_step(sc, params, state)
        out.append(golden_record(record))
    return out


def main() -> None:
    records = base_records()
    GOLDEN.parent.mkdir(parents=True, exist_ok=True)
    GOLDEN.write_text("".join(json.dumps(r) + "\n" for r in records))
    print(f"wrote {len(records)} steps to {GOLDEN.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
