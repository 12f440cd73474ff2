"""The command line's conventions: the description and help (metavars, units, defaults, help on
positionals), "did you mean" for keys and scenario names, `covtrack scenarios`, and `compare`
printing the parameter differences first."""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

import pytest

from covtrack.supervisor import shipped
from covtrack.supervisor.cli import build_parser, main

ROOT = Path(__file__).resolve().parents[1]
CLI = [sys.executable, "-m", "covtrack"]


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


def _help(*argv: str, capsys) -> str:
    with pytest.raises(SystemExit):
        build_parser().parse_args([*argv, "--help"])
    return capsys.readouterr().out


def test_top_help_is_a_description_with_examples_not_a_docstring(capsys):
    text = _help(capsys=capsys)
    assert "``" not in text and "argparse" not in text
    assert "Tardós" in text and "examples:" in text and "covtrack run base" in text
    for name in ("run", "scenarios", "compare", "sweep", "plot", "resume", "view"):
        assert f"    {name} " in text or f"    {name}\n" in text, name


def test_every_flag_shows_a_metavar_of_a_few_capitals_and_every_positional_has_help(capsys):
    for name, sub in _subparsers(build_parser()).items():
        for action in sub._actions:
            if action.option_strings and action.nargs != 0 and not action.choices:
                metavar = action.metavar or action.dest.upper()
                assert "_" not in metavar.replace("KIND:ID@step:K", ""), (name, metavar)
                assert len(metavar) <= 16, (name, metavar)
            if not action.option_strings and not isinstance(action, argparse._SubParsersAction):
                assert action.help, f"{name} {action.dest}: no help"


def test_run_help_shows_defaults_and_units(capsys):
    text = " ".join(_help("run", capsys=capsys).split())
    for shown in ("--out PATH parent folder of run directories (default: runs)",
                  "--step-timeout S", "[s]", "(default: 60.0)", "--connect-timeout-ms MS",
                  "[ms]", "(default: 30000)", "--low-latency", "default: off"):
        assert shown in text, shown
    assert "(default: None)" not in text and "(default: False)" not in text


def test_an_unknown_set_key_names_the_closest_key(tmp_path, capsys):
    code = main(["run", "base", "--centralized", "--set", "agents.sensign_radius_m=2.5",
                 "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1
    assert "agents.sensign_radius_m: unknown key (value 2.5); did you mean " \
           "agents.sensing_radius_m? the keys are" in err
    assert not any(tmp_path.iterdir())


def test_an_unknown_scenario_name_names_the_closest_shipped_ones(tmp_path, capsys):
    for arg, hint in (("bse", "did you mean scenarios/base.toml?"),
                      ("scenarios/importanse.toml", "did you mean scenarios/importance.toml?"),
                      ("zzzz", "`covtrack scenarios` lists the shipped ones")):
        code = main(["run", arg, "--centralized", "--out", str(tmp_path)])
        err = capsys.readouterr().err
        assert code == 2 and err == f"covtrack: error: {arg}: file not found; {hint}\n"
    assert not any(tmp_path.iterdir())


def test_a_shipped_name_runs_that_scenario(tmp_path):
    assert shipped.resolve("base") == Path("scenarios/base.toml")
    assert shipped.resolve("velocity", "sweeps") == Path("scenarios/sweeps/velocity.toml")
    assert shipped.resolve(str(ROOT / "scenarios" / "base.toml")) == ROOT / "scenarios/base.toml"
    res = subprocess.run([*CLI, "run", "triangle", "--centralized", "--set", "run.steps=2",
                          "--out", str(tmp_path), "--run-id", "t", "--rerun", "off",
                          "--no-progress"], cwd=ROOT, capture_output=True, text=True,
                         timeout=120)
    assert res.returncode == 0, res.stderr
    assert "(from scenarios/triangle.toml)" in (tmp_path / "t" / "scenario.toml").read_text()


def test_scenarios_lists_every_shipped_file_with_its_first_sentence(tmp_path):
    res = subprocess.run([*CLI, "scenarios"], cwd=tmp_path, capture_output=True, text=True,
                         timeout=60)  # elsewhere than the checkout: the source tree's folder
    assert res.returncode == 0, res.stderr
    files = sorted((ROOT / "scenarios").glob("*.toml"))
    sweeps = sorted((ROOT / "scenarios" / "sweeps").glob("*.toml"))
    for p in (*files, *sweeps):
        assert f"  {p.stem} " in res.stdout and str(p) in res.stdout, p.name
    assert "base " in res.stdout and "6 agents, 12 targets, boundaries, 60 steps" in res.stdout
    assert "The paper's base experiment (Sec. 5)" in res.stdout
    assert res.stdout.index("sweeps (") > res.stdout.index("  triangle ")


def test_compare_prints_parameter_differences_first_and_judges_the_steps(tmp_path):
    def run(rid: str, *extra: str) -> None:
        res = subprocess.run([*CLI, "run", "base", "--centralized", "--set", "run.steps=3",
                              "--out", str(tmp_path), "--run-id", rid, "--rerun", "off",
                              "--no-progress", *extra], cwd=ROOT, capture_output=True,
                             timeout=120)
        assert res.returncode == 0, res.stderr

    run("a")
    run("faults", "--fault-seed", "9")  # a parameter that does not change the steps
    run("s", "--set", "agents.sensing_radius_m=2.9")
    same = subprocess.run([*CLI, "compare", str(tmp_path / "a"), str(tmp_path / "faults")],
                          capture_output=True, text=True, timeout=60)
    lines = same.stdout.splitlines()
    assert same.returncode == 0 and lines[-1] == "equal"
    assert lines[0].startswith("parameters differ (1; information only")
    assert lines[1] == "  faults.seed: 0 vs 9"
    diff = subprocess.run([*CLI, "compare", str(tmp_path / "a"), str(tmp_path / "s")],
                          capture_output=True, text=True, timeout=60)
    lines = diff.stdout.splitlines()
    assert diff.returncode == 1 and lines[1] == "  agents.sensing_radius_m: 3.0 vs 2.9"
    assert lines[-1].endswith("differences") and "step 0" in diff.stdout
    assert diff.stdout.index("agents.sensing_radius_m") < diff.stdout.index("step 0")


def _refused(argv: list[str], capsys) -> str:
    """The one stderr line of a command line argparse refuses (exit status 2)."""
    with pytest.raises(SystemExit) as exc:
        main(argv)
    out, err = capsys.readouterr()
    assert exc.value.code == 2 and out == "" and err.count("\n") == 1, err
    return err.rstrip("\n")


@pytest.mark.parametrize(("argv", "line"), [
    (["rn"], "covtrack: error: 'rn' is not a subcommand; did you mean run? (see covtrack --help)"),
    (["scenaros"], "covtrack: error: 'scenaros' is not a subcommand; did you mean scenarios? "
                   "(see covtrack --help)"),
    (["--verison"], "covtrack: error: unrecognized arguments: --verison; did you mean "
                    "--version? (see covtrack --help)"),
    ([], "covtrack: error: the following arguments are required: SUBCOMMAND (see covtrack "
         "--help)"),
    (["run", "base", "--centralised"], "covtrack: error: unrecognized arguments: --centralised; "
                                       "did you mean --centralized? (see covtrack run --help)"),
    (["run", "base", "--rerun", "fiel"],
     "covtrack: error: argument --rerun: invalid choice 'fiel' (choose from file, spawn, serve, "
     "connect, off); did you mean file? (see covtrack run --help)"),
    (["run", "base", "--set", "run.steps"],
     "covtrack: error: argument --set: 'run.steps': expected KEY=VALUE, e.g. run.steps=30 (see "
     "covtrack run --help)"),
    (["sweep", "velocity", "--set", "=3"],
     "covtrack: error: argument --set: '=3': expected KEY=VALUE, e.g. run.steps=30 (see "
     "covtrack sweep --help)"),
    (["supervisor", "base", "--run-id", "a", "--sett", "run.steps=3"],
     "covtrack: error: unrecognized arguments: --sett run.steps=3; did you mean --set? (see "
     "covtrack supervisor --help)"),
    (["compare", "a", "b", "--toll", "1"], "covtrack: error: unrecognized arguments: --toll 1; "
                                           "did you mean --tol? (see covtrack compare --help)"),
])
def test_a_command_line_mistake_is_one_line_naming_the_closest(argv, line, capsys, tmp_path,
                                                                 monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert _refused(argv, capsys) == line
    assert not any(tmp_path.iterdir())


@pytest.mark.parametrize(("flags", "line"), [
    (["--loss", "1.5"], "--loss 1.5: faults.loss: must be in [0, 0.95], got 1.5"),
    (["--policy", "bogus"], "--policy bogus: faults.policy: must be respawn or drop, got 'bogus'"),
    (["--kill", "agent:1@step:2", "--kill", "agent:99@step:3"],
     "--kill agent:99@step:3: faults.kill[1]: no such process: the scenario has 6 agents (ids 0 "
     "to 5), got 'agent:99'"),
])
def test_an_error_a_flag_caused_names_the_flag_not_the_scenario_file(flags, line, tmp_path,
                                                                      capsys):
    code = main(["run", "base", "--centralized", "--out", str(tmp_path), *flags])
    err = capsys.readouterr().err
    assert code == 2 and err == f"covtrack: error: {line}\n"
    assert not any(tmp_path.iterdir())
    same = main(["run", "base", "--centralized", "--out", str(tmp_path), "--set",
                 "faults.loss=1.5"])  # set by --set: the file's key, named as before
    assert same == 2 and capsys.readouterr().err.startswith("covtrack: error: scenarios/base.toml")
