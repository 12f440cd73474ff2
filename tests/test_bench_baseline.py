"""`benchmarks/bench_baseline.py` compares two trees on one scenario: the file it writes must
describe the swarm-scale scenario for this code and for the old tree alike, and the old tree's
only patch (a longer start-up wait) must fail loudly if it no longer applies."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from benchmarks.bench_baseline import BASELINE, patience, scenario_file
from benchmarks.bench_scale import scenario
from benchmarks.core_ab import tree_env, unpack
from covtrack.common.scenario.schema import load

ROOT = Path(__file__).resolve().parents[1]
SHAPE = ("import json, sys\n"
         "import covtrack.common\n"
         "from covtrack.common.scenario.schema import load\n"
         "sc = load(sys.argv[1])\n"
         "print(json.dumps({'agents': [list(p) for p in sc.agents.positions],\n"
         "                  'targets': sc.n_targets, 'steps': sc.run.steps,\n"
         "                  'r': sc.agents.comm_radius_m, 's': sc.agents.sensing_radius_m,\n"
         "                  'lease': sc.faults.lease_ms,\n"
         "                  'package': covtrack.common.__file__}))\n")


def _shape(pythonpath: str | None, path: Path) -> dict:
    res = subprocess.run([sys.executable, "-c", SHAPE, str(path)], env=tree_env(pythonpath),
                         cwd=path.parent, capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout)


@pytest.mark.parametrize("n", [6, 100])
def test_the_scenario_file_is_the_swarm_scale_scenario_for_this_code(tmp_path, n):
    want = scenario(n, 10)
    got = load(scenario_file(n, tmp_path))
    assert got.agents.positions == want.agents.positions
    assert (got.n_targets, got.targets.formation, got.targets.motion) == (
        want.n_targets, want.targets.formation, want.targets.motion)
    assert (got.agents.comm_radius_m, got.agents.sensing_radius_m) == (6.0, 3.0)
    assert load(scenario_file(n, tmp_path, lease_ms=10_000)).faults.lease_ms == 10_000


def test_the_old_tree_reads_the_same_scenario_and_takes_its_patch(tmp_path, capsys):
    have = subprocess.run(["git", "-C", str(ROOT), "cat-file", "-e", f"{BASELINE}^{{commit}}"],
                          capture_output=True)
    if have.returncode != 0:
        pytest.skip(f"{BASELINE} is not in this clone's history (a shallow clone)")
    pkg = unpack(BASELINE, tmp_path)
    patience(tmp_path / "src")
    barrier = (tmp_path / "src" / "common" / "protocol" / "barrier.py").read_text()
    assert "startup_s: float = 600.0" in barrier
    for lease in (None, 10_000):
        path = scenario_file(100, tmp_path, lease_ms=lease)
        old, new = _shape(str(pkg), path), _shape(None, path)
        assert old.pop("package").startswith(str(tmp_path))  # the old tree was the one read
        assert not new.pop("package").startswith(str(tmp_path))
        assert old == new and len(old["agents"]) == 100 and old["targets"] == 12
    patience(tmp_path / "src")  # applied already: nothing left to lengthen, said, unchanged
    assert "no 'startup_s: float = 60.0' line" in capsys.readouterr().out
    after = (tmp_path / "src" / "common" / "protocol" / "barrier.py").read_text()
    assert after == barrier
