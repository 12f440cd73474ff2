"""docs/cli.md and README.md cannot drift from the command line: docs/cli.md and the README's
synopsis block are what ``supervisor/cli_doc.py`` makes of the argparse parsers (``make
cli-doc`` rewrites both), every flag of every subcommand is in docs/cli.md, the README's
scenario list names every shipped scenario, and its sample output has the shape of a real
``make run``, line by line."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from covtrack.supervisor import cli_doc, shipped
from covtrack.supervisor.cli import build_parser

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")
CLI_MD = ROOT / "docs" / "cli.md"
REGENERATE = "docs/cli.md or README.md's synopsis differs from the parsers: run `make cli-doc`"


def test_docs_cli_md_is_what_the_parsers_give():
    assert CLI_MD.read_text(encoding="utf-8") == cli_doc.markdown(), REGENERATE


def test_the_readme_holds_the_generated_synopsis_and_links_docs_cli_md():
    assert cli_doc.readme_block() in README, REGENERATE
    assert "[`docs/cli.md`](docs/cli.md)" in README
    assert cli_doc.with_readme_block(README, cli_doc.readme_block()) == README
    with pytest.raises(ValueError, match="no block between"):
        cli_doc.with_readme_block("# a README without the markers\n", cli_doc.readme_block())


def test_every_flag_of_every_subcommand_is_in_its_section_of_docs_cli_md():
    text = CLI_MD.read_text(encoding="utf-8")
    sections = dict(re.findall(r"^## `covtrack (\w+)`\n(.*?)(?=^## |\Z)", text, re.S | re.M))
    subs = cli_doc.subcommands(build_parser())
    assert sorted(sections) == sorted(name for name, _, _ in subs)
    for name, _, parser in subs:
        for action in parser._actions:
            for flag in action.option_strings:
                if flag not in ("-h", "--help"):
                    assert f"`{flag}`" in sections[name], f"covtrack {name} {flag}"
                    assert flag in "".join(cli_doc.synopsis(name, parser)) or flag.startswith(
                        "-") and len(flag) == 2, f"covtrack {name} {flag}: not in the synopsis"


def test_the_synopsis_wraps_under_the_subcommand_and_groups_exclusive_flags():
    run = next(p for name, _, p in cli_doc.subcommands(build_parser()) if name == "run")
    lines = cli_doc.synopsis("run", run, width=60)
    assert lines[0].startswith("covtrack run SCENARIO [--centralized]")
    assert all(len(line) <= 60 for line in lines)
    assert all(line.startswith(" " * 13 + "[") for line in lines[1:])
    assert "[--low-latency | --no-low-latency]" in " ".join(lines)
    assert "[--set KEY=VALUE ...]" in " ".join(lines)


def test_the_readme_scenario_list_names_every_shipped_scenario():
    (para,) = re.findall(r"^Scenarios \(`scenarios/`.*?(?=\n\n)", README, re.S | re.M)
    named = set(re.findall(r"`(\w+)`", para))
    files = {p.stem for p in shipped.package_folder().glob("*.toml")}
    assert len(files) >= 9 and files - named == set(), f"README's list lacks {files - named}"


def _pattern(sample: str) -> re.Pattern:
    """A README sample line as a pattern: each token with a ``/`` a path, each number any
    number, ``…`` anything."""
    parts = []
    for token in re.split(r"( +)", sample):
        if token == "…":
            parts.append(".*")
        elif "/" in token and not token.startswith("("):
            parts.append(r"\S+")
        else:
            parts.append(re.sub(r"\\?\d+(?:\\\.\d+)?", r"[0-9]+(?:\\.[0-9]+)?", re.escape(token)))
    return re.compile("".join(parts))


def test_a_sample_line_pattern_takes_numbers_and_paths_but_not_other_words():
    pat = _pattern("completed: 60 steps -> runs/base-20261213-041500-ab12")
    assert pat.fullmatch("completed: 7 steps -> /tmp/x/base-20261224-151117-00d4")
    assert not pat.fullmatch("aborted: 7 steps -> /tmp/x/base")
    assert _pattern("H = 24.757 m^4, connected").fullmatch("H = 1.5 m^4, connected")


@pytest.mark.integration
@pytest.mark.plots
def test_the_readme_sample_output_has_the_shape_of_a_real_make_run(tmp_path):
    (block,) = re.findall(r"```\n(start-up: .*?)\n```", README, re.S)
    sample = block.splitlines()
    res = subprocess.run([sys.executable, "-m", "covtrack", "run", "scenarios/base.toml",
                          "--set", "run.steps=10", "--out", str(tmp_path)], cwd=ROOT,
                         capture_output=True, text=True, timeout=240)
    assert res.returncode == 0, res.stderr[-3000:]
    err = res.stderr.splitlines()
    bars = [line for line in err if line.startswith("[")]  # off a terminal: a line every 2 s;
    real = [line for line in err if not line.startswith("[")][:1] + bars[-1:]  # a tty: one
    real += res.stdout.splitlines()
    assert len(real) == len(sample), (sample, real)
    for want, got in zip(sample, real, strict=True):
        assert _pattern(want).fullmatch(got), (want, got)
