"""The shipped scenarios and sweeps: ``covtrack scenarios``, scenario names, "did you mean".

Shipped scenarios are the ``*.toml`` files of a ``scenarios/`` folder: the one in the current
directory first, then the one of the source tree covtrack was installed from (an editable
install; a wheel has none).  Sweeps are the files of ``scenarios/sweeps/``.  ``covtrack run
base`` runs ``scenarios/base.toml``: a scenario argument that is no file but a shipped name is
that file.  A name or path that is neither is one error line with the closest shipped names
(``difflib``).
"""

from __future__ import annotations

import difflib
import re
import textwrap
from pathlib import Path

from covtrack.common.scenario.schema import ScenarioError, load

SOURCE_TREE = Path(__file__).resolve().parents[1]


def folders() -> list[Path]:
    """The ``scenarios/`` folders searched, in order (each once)."""
    out: list[Path] = []
    for d in (Path.cwd() / "scenarios", SOURCE_TREE / "scenarios"):
        if d.is_dir() and all(d.resolve() != o.resolve() for o in out):
            out.append(d)
    return out


def _shown(path: Path) -> Path:
    try:
        return path.resolve().relative_to(Path.cwd().resolve())
    except ValueError:
        return path


def shipped(sub: str = "") -> dict[str, Path]:
    """``{name: path}`` of the shipped scenarios (``sub="sweeps"``: the sweeps), sorted."""
    found: dict[str, Path] = {}
    for d in folders():
        for p in sorted((d / sub).glob("*.toml")):
            found.setdefault(p.stem, _shown(p))
    return dict(sorted(found.items()))


def suggestion(text: str, names: dict[str, Path]) -> str:
    """``did you mean scenarios/base.toml?`` for the closest names, or where to look."""
    close = difflib.get_close_matches(Path(text).stem, list(names), n=3, cutoff=0.6)
    if close:
        return "did you mean " + " or ".join(str(names[c]) for c in close) + "?"
    return "`covtrack scenarios` lists the shipped ones"


def resolve(arg: str, sub: str = "") -> Path:
    """The scenario (``sub="sweeps"``: sweep) file ``arg`` names: the file itself, or a
    shipped one by name; else a ``ScenarioError`` with the closest shipped names."""
    path = Path(arg)
    if path.exists():
        return path
    names = shipped(sub)
    if arg in names:
        return names[arg]
    raise ScenarioError(f"{arg}: file not found; {suggestion(arg, names)}")


def description(path: Path, width: int = 96) -> str:
    """The first sentence of the file's leading comment block, shortened to ``width``."""
    lines = []
    for line in path.read_text(encoding="utf-8").splitlines():
        if not line.startswith("#"):
            break
        lines.append(line.lstrip("#").strip())
    first = re.split(r"(?<=[.!?])\s+(?=[A-Z])", " ".join(lines).strip(), maxsplit=1)[0]
    return textwrap.shorten(first, width, placeholder=" ...")


def _facts(path: Path) -> str:
    try:
        sc = load(path)
    except ScenarioError as exc:
        return f"(does not load: {exc})"
    return (f"{sc.n_agents} agents, {sc.n_targets} targets, {sc.tracking.method}, "
            f"{sc.run.steps} steps")


def listing() -> list[str]:
    """The lines of ``covtrack scenarios``: per file its name, path (and size), then what its
    leading comment says."""
    scenarios, sweeps = shipped(), shipped("sweeps")
    if not scenarios and not sweeps:
        return ["no scenarios/ folder here or in covtrack's source tree"]
    width = max(map(len, [*scenarios, *sweeps]))
    pad = " " * (width + 4)
    lines = ["scenarios (covtrack run NAME; docs/scenarios.md):"]
    lines += [f"  {n:<{width}}  {p}: {_facts(p)}\n{pad}{description(p)}"
              for n, p in scenarios.items()]
    if sweeps:
        lines.append("sweeps (covtrack sweep PATH; docs/reproduction.md):")
        lines += [f"  {n:<{width}}  {p}\n{pad}{description(p)}" for n, p in sweeps.items()]
    return lines


def add_parser(sub) -> None:
    sub.add_parser("scenarios", help="list the shipped scenarios and sweeps",
                   description="List the shipped scenarios (scenarios/*.toml) with their size "
                   "and first comment line, and the sweeps (scenarios/sweeps/*.toml).")


def cmd_scenarios(args) -> int:
    for line in listing():
        print(line)
    return 0
