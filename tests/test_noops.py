"""Flags and keys that change nothing in the chosen mode (supervisor.run.noops): one
``covtrack: warning:`` line each on stderr, and the same lines in summary.json ``warnings``
(sweep.json's for identical replicates); nothing said when they do change something."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from covtrack.common.scenario.schema import load
from covtrack.supervisor.cli import main
from covtrack.supervisor.run.noops import centralized_noops, seeds_reach_nothing
from covtrack.supervisor.run.options import RunOptions

ROOT = Path(__file__).resolve().parents[1]
BASE = ROOT / "scenarios" / "base.toml"


def _central(tmp_path: Path, capsys, *flags: str) -> tuple[list[str], list[str]]:
    """(the warning lines on stderr, summary.json warnings) of a 2-step centralised run."""
    code = main(["run", str(BASE), "--centralized", "--set", "run.steps=2", "--rerun", "off",
                 "--no-progress", "--out", str(tmp_path), "--run-id", "r", *flags])
    assert code == 0
    err = capsys.readouterr().err
    summary = json.loads((tmp_path / "r" / "summary.json").read_text())
    return [ln for ln in err.splitlines() if ln.startswith("covtrack: warning: ")], \
        summary["warnings"]


@pytest.mark.parametrize("flags, says", [
    (["--kill", "agent:3@step:1"], "--kill / faults.kill ['agent:3@step:1']: a centralised run "
                                   "starts no process to kill; ignored"),
    (["--chaos-kill", "0.2"], "--chaos-kill / faults.chaos_kill_prob = 0.2: a centralised run "
                              "starts no process to kill; ignored"),
    (["--policy", "drop"], "--policy / faults.policy = 'drop': a centralised run loses no "
                           "process; ignored"),
    (["--open"], "--open: a centralised run opens no Zenoh session; ignored"),
    (["--loss", "0.2"], "link faults (faults.loss = 0.2) under reliable delivery: they can "
                        "change only a distributed run's time, nothing in a centralised run "
                        "(--delivery best-effort makes them change the data); ignored"),
    (["--latency-ms", "5", "--jitter-ms", "1", "--duplicate", "0.1", "--reorder", "0.1"],
     "link faults (faults.latency_ms = 5, faults.jitter_ms = 1, faults.duplicate = 0.1, "
     "faults.reorder = 0.1) under reliable delivery"),
])
def test_a_flag_that_a_centralised_run_ignores_is_one_warning_line(flags, says, tmp_path,
                                                                    capsys):
    lines, listed = _central(tmp_path, capsys, *flags)
    assert len(lines) == 1 and len(listed) == 1
    assert lines[0] == f"covtrack: warning: {listed[0]}" and listed[0].startswith(says)


def test_a_secret_file_with_centralized_is_one_warning_line(tmp_path, capsys):
    secret = tmp_path / "secret"
    secret.write_text("x" * 32)
    secret.chmod(0o600)
    lines, listed = _central(tmp_path, capsys, "--secret-file", str(secret))
    assert listed == ["--secret-file: a centralised run opens no Zenoh session; ignored"]
    assert lines == [f"covtrack: warning: {listed[0]}"]


def test_a_plain_centralised_run_and_faults_that_change_it_say_nothing(tmp_path, capsys):
    assert _central(tmp_path / "a", capsys) == ([], [])
    # best-effort delivery: the loss changes the data a centralised run computes
    assert _central(tmp_path / "b", capsys, "--loss", "0.2", "--delivery", "best-effort") \
        == ([], [])


def test_the_checks_read_the_scenario_keys_too():
    sc = load(BASE, ["faults.kill=[\"agent:1@step:3\"]", 'faults.policy="drop"',
                     "faults.links=[{src = \"agent:0\", dst = \"agent:1\", loss = 0.5}]"])
    found = centralized_noops(sc, RunOptions())
    assert [w.split(":")[0] for w in found] == ["--kill / faults.kill ['agent",
                                                "--policy / faults.policy = 'drop'",
                                                "link faults (faults.links (1)) under reliable "
                                                "delivery"]
    assert centralized_noops(load(BASE), RunOptions(low_latency=True, connect="tcp/h:1")) == [
        "--connect: a centralised run opens no Zenoh session; ignored",
        "--low-latency: a centralised run opens no Zenoh session; ignored"]


def test_seeds_reach_a_draw_only_through_noise_best_effort_faults_or_chaos():
    plain, noisy = load(BASE), load(BASE, ["agents.noise_std_m=0.1"])
    lossy = load(BASE, ["faults.loss=0.2", 'faults.delivery="best-effort"'])
    reliable_loss = load(BASE, ["faults.loss=0.2"])
    chaos = load(BASE, ["faults.chaos_kill_prob=0.1"])
    assert seeds_reach_nothing([plain], ["run.seed"], False)
    assert not seeds_reach_nothing([plain, noisy], ["run.seed"], False)
    assert seeds_reach_nothing([noisy], ["faults.seed"], False)  # the noise is run.seed's
    assert not seeds_reach_nothing([lossy], ["faults.seed"], False)
    assert seeds_reach_nothing([reliable_loss], ["faults.seed"], True)  # time only
    assert seeds_reach_nothing([chaos], ["faults.seed"], False)
    assert not seeds_reach_nothing([chaos], ["faults.seed"], True)


def test_replicates_over_a_scenario_without_randomness_are_one_warning(tmp_path, capsys):
    spec = tmp_path / "s.toml"
    spec.write_text(f'[sweep]\nname = "plain"\nbase = "{BASE}"\nsteps = 2\n'
                    'metric = "cost_H"\n'
                    '[vary]\nkey = "agents.sensing_radius_m"\nvalues = [2.5, 3.0]\n')
    code = main(["sweep", str(spec), "--seeds", "0-2", "--workers", "1", "--no-progress",
                 "--out", str(tmp_path / "out")])
    assert code == 0
    err = capsys.readouterr().err
    summary = json.loads((tmp_path / "out" / "plain" / "sweep.json").read_text())
    assert summary["warnings"] == [
        "--seeds / replicates.seeds: 3 seeds written to run.seed, which no random draw of these "
        "scenarios reads (no localisation noise, no link fault under best-effort delivery): "
        "the replicates are identical runs"]
    assert err.count("covtrack: warning: ") == 1 and summary["warnings"][0] in err
