"""Integration: best-effort runs over Zenoh equal their centralised runs (real runs).

``covtrack run scenarios/base.toml --delivery best-effort --loss 0.2 --fault-seed 1`` and the
same with ``--centralized`` give equal runs (``covtrack compare`` exits 0), though beacons were
lost: the channel is a pure function both runners evaluate, and the link layer underneath still
retransmits what its own 20 % loss drops; the same for the importance functions and
the network information model (``tracking.information = "network"``).  Without
``--delivery`` (reliable, the default) a run with 20 % loss equals the loss-free run.  The
in-memory harness covers many schedules (``tests/test_besteffort.py``).
"""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import pytest

from covtrack.common.control.lloyd import Params
from covtrack.common.protocol.medium import in_range
from covtrack.common.scenario.schema import load
from covtrack.supervisor.output.rundir import read_metrics, read_steps

pytestmark = pytest.mark.integration
ROOT = Path(__file__).resolve().parents[1]
CLI = [sys.executable, "-m", "covtrack"]
FLAGS = ["--delivery", "best-effort", "--loss", "0.2", "--fault-seed", "1", "--set", "run.steps=20"]


def _covtrack(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=300, cwd=ROOT)


def _run(tmp_path: Path, name: str, scenario: str, *flags: str) -> Path:
    done = _covtrack("run", scenario, *flags, "--out", str(tmp_path), "--rerun", "off",
                     "--no-progress", "--run-id", name)
    assert done.returncode == 0, done.stderr
    return tmp_path / name


def _equal(a: Path, b: Path) -> None:
    same = _covtrack("compare", str(a), str(b))
    assert same.returncode == 0, same.stdout + same.stderr


def test_best_effort_distributed_equals_centralised_from_the_command_line(tmp_path):
    common = ["run", "scenarios/base.toml", *FLAGS, "--out", str(tmp_path), "--rerun", "off",
              "--no-progress"]
    dist = _covtrack(*common, "--run-id", "dist")
    assert dist.returncode == 0, dist.stderr
    cent = _covtrack(*common, "--run-id", "cent", "--centralized")
    assert cent.returncode == 0, cent.stderr
    same = _covtrack("compare", str(tmp_path / "dist"), str(tmp_path / "cent"))
    assert same.returncode == 0, same.stdout + same.stderr
    rows = read_metrics(tmp_path / "dist")
    assert sum(r["beacons_missing"] for r in rows) > 0  # the premise: beacons were lost
    assert sum(r["msgs_retransmitted"] for r in rows) > 0  # and the link layer still retries
    recs = read_steps(tmp_path / "dist")
    assert len(recs) == 20 and all("beacons_missing" in a for a in recs[0]["agents"])
    # every beacon of the radio medium's links was either sent or missed by its receiver
    params = Params.from_scenario(load(str(tmp_path / "dist" / "scenario.toml")))
    for rec, row in zip(recs, rows, strict=True):
        pos = {a["id"]: tuple(a["pos"]) for a in rec["agents"]}
        pairs = sum(map(len, in_range(pos, params, rec["step"]).values()))
        assert row["msgs_AgentPos"] + row["beacons_missing"] == pairs, rec["step"]


@pytest.mark.parametrize("scenario, extra", [
    ("importance", []), ("base", ["--set", 'tracking.information="network"'])],
    ids=["importance", "network"])
def test_other_strategies_best_effort_distributed_equal_centralised(tmp_path, scenario, extra):
    name = f"scenarios/{scenario}.toml"
    dist = _run(tmp_path, "dist", name, *FLAGS, *extra)
    cent = _run(tmp_path, "cent", name, *FLAGS, *extra, "--centralized")
    _equal(dist, cent)
    rows = read_metrics(dist)
    assert sum(r["beacons_missing"] for r in rows) > 0
    reliable = _run(tmp_path, "reliable", name, "--set", "run.steps=20", *extra,
                    "--centralized")
    assert max(r["divergence_m"] for r in rows) > 0.1  # the loss did change the run
    assert _covtrack("compare", str(dist), str(reliable)).returncode != 0


def test_without_delivery_a_lossy_run_equals_the_loss_free_run(tmp_path):
    lossy = _run(tmp_path, "lossy", "scenarios/base.toml", "--loss", "0.2", "--fault-seed", "1",
                 "--set", "run.steps=20")
    clean = _run(tmp_path, "clean", "scenarios/base.toml", "--set", "run.steps=20",
                 "--centralized")
    _equal(lossy, clean)
    rows = read_metrics(lossy)
    assert sum(r["msgs_lost"] for r in rows) > 0  # frames were lost, and recovered
    assert all(math.isnan(r["beacons_missing"]) for r in rows)
