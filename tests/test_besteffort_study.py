"""The best-effort study: its two sweep files expand to the study's grids with the fault seeds as
replicates, and the study's summary computed from a sweep's ``sweep_steps.csv`` equals the one
it computes by simulating the runs itself (benchmarks/study_besteffort.py)."""

from __future__ import annotations

from pathlib import Path

import pytest

import covtrack
from benchmarks import study_besteffort as study
from covtrack.supervisor.study import sweep

ROOT = Path(__file__).resolve().parents[1]
SWEEPS = ROOT / "scenarios" / "sweeps"


def _faults(name: str):
    cases = sweep.expand(sweep.load_sweep(SWEEPS / f"{name}.toml"))
    return [c.scenario.faults for c in cases]


@pytest.mark.parametrize("name", ["besteffort", "besteffort_separating"])
def test_the_loss_sweeps_are_loss_by_max_age_by_five_fault_seeds(name):
    got = {(f.loss, f.max_age_steps, f.seed) for f in _faults(name)}
    assert got == {(v, a, s) for v in study.LOSSES for a in study.AGES for s in range(5)}
    assert {f.delivery for f in _faults(name)} == {"best-effort"}


def test_the_deadline_sweep_is_deadline_by_max_age_by_five_fault_seeds_against_latency():
    faults = _faults("besteffort_deadline")
    got = {(f.deadline_ms, f.max_age_steps, f.seed) for f in faults}
    assert got == {(d, a, s) for d in study.DEADLINES for a in study.AGES for s in range(5)}
    assert {(f.delivery, f.loss, f.latency_ms, f.jitter_ms) for f in faults} == {
        ("best-effort", 0.0, 5.0, 10.0)}


def test_measures_count_what_they_say():
    nan = float("nan")
    rows = [{"connected": c, "targets_covered": t, "max_tree_link_ratio": x, "divergence_m": d,
             "tree_components": n}
            for c, t, x, d, n in ((True, 4, 0.5, 0.0, 1), (False, 6, 1.2, 1.0, 2),
                                  (True, 8, nan, 2.0, 3))]
    assert study.measures(rows) == {"split": 2.0, "disconnected": 1.0, "broken": 1.0,
                                    "covered": 6.0, "divergence": 1.0}
    sd = study.mean_sd([{k: v for k in study.MEASURES} for v in (1.0, 3.0)])
    assert sd["covered"] == pytest.approx((2.0, 2.0 ** 0.5))  # the sample sd, as the bands


def test_the_study_from_a_sweep_equals_the_study_by_simulation(tmp_path):
    spec = tmp_path / "besteffort.toml"
    spec.write_text((SWEEPS / "besteffort.toml").read_text()
                    .replace('base = "../base.toml"', f'base = "{(ROOT / "scenarios/base.toml")}"')
                    .replace("[0.0, 0.1, 0.2, 0.3, 0.4, 0.5]", "[0.0, 0.3]")
                    .replace("values = [0, 1, 3]", "values = [0, 2]"))
    s = covtrack.sweep(spec, out=tmp_path / "out", seeds=[0, 1], steps=12, workers=1)
    assert all(c["outcome"] == "completed" for c in s["cases"]) and len(s["cases"]) == 8
    got = study.from_sweep(Path(s["path"]) / "sweep_steps.csv", "faults.loss")
    want = study.simulate(12, 2, {"besteffort": (0.0, 0.3)}, ages=(0, 2))["besteffort"]
    assert got.keys() == want.keys()
    for point, m in want.items():
        for k in study.MEASURES:
            assert got[point][k] == pytest.approx(m[k], abs=1e-9), (point, k)
    assert want[(0.3, 0)]["divergence"][0] > 0.1 and want[(0.0, 0)]["divergence"] == (0.0, 0.0)
    assert want[(0.3, 0)]["split"][0] > 0 and want[(0.0, 0)]["split"] == (0.0, 0.0)
