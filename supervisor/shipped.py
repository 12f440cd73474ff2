"""The shipped scenarios and sweeps: ``covtrack scenarios``, scenario names, "did you mean".

The shipped scenarios are the package data ``covtrack.scenario_files`` (``*.toml``; the sweeps:
``covtrack.scenario_files.sweeps``), built from the repository's ``scenarios/`` folder and read with
``importlib.resources``, so that an installed wheel has them wherever it runs.  A
``scenarios/`` folder in the current directory (e.g. one ``covtrack scenarios --copy
scenarios`` wrote, then edited) is searched first.  ``covtrack run base`` runs the shipped
``base.toml``: a scenario argument that is no file but a shipped name is that file.  A name or
path that is neither is one error line with the closest shipped names and files (``difflib``).
"""

from __future__ import annotations

import difflib
import re
import shutil
import textwrap
from importlib import resources
from pathlib import Path

from covtrack.common.scenario.schema import ScenarioError, load

PACKAGE = "covtrack.scenario_files"


def package_folder() -> Path | None:
    """The installed folder of the shipped scenarios (None: not installed with covtrack)."""
    try:
        folder = resources.files(PACKAGE)
    except ModuleNotFoundError:
        return None
    return Path(str(folder)) if Path(str(folder)).is_dir() else None


def folders() -> list[Path]:
    """The scenario folders searched, in order (each once): ./scenarios, the package's."""
    out: list[Path] = []
    for d in (Path.cwd() / "scenarios", package_folder()):
        if d is not None and d.is_dir() and all(d.resolve() != o.resolve() for o in out):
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


def _name_or_path(name: str, path: Path) -> str:
    """How a suggestion is written: the path when it is below the current directory (short),
    else the shipped name (``covtrack run base`` takes it)."""
    return str(path) if not path.is_absolute() else name


def _nearby_files(text: str) -> list[tuple[str, str]]:
    """``(stem, shown path)`` of the TOML files in the folder ``text`` points into (or here)."""
    folder = Path(text).parent
    if not folder.is_dir():
        return []
    return [(p.stem, str(_shown(p))) for p in sorted(folder.glob("*.toml"))]


def suggestion(text: str, names: dict[str, Path]) -> str:
    """``did you mean scenarios/base.toml?`` for the closest shipped names and nearby files, or
    where to look."""
    candidates = [(n, _name_or_path(n, p)) for n, p in names.items()] + _nearby_files(text)
    close = difflib.get_close_matches(Path(text).stem, {n for n, _ in candidates}, n=3,
                                      cutoff=0.6)
    shown = list(dict.fromkeys(s for c in close for n, s in candidates if n == c))
    if shown:
        return "did you mean " + " or ".join(shown[:3]) + "?"
    return "`covtrack scenarios` lists the shipped ones"


def resolve(arg: str | Path, sub: str = "") -> Path:
    """The scenario (``sub="sweeps"``: sweep) file ``arg`` names: the file itself, or a
    shipped one by name; else a ``ScenarioError`` with the closest shipped names and files."""
    path = Path(arg)
    if path.exists():
        return path
    names = shipped(sub)
    if str(arg) in names:
        return names[str(arg)]
    raise ScenarioError(f"{arg}: file not found; {suggestion(str(arg), names)}")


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
        return [f"no shipped scenarios: the package data {PACKAGE} is missing (reinstall "
                "covtrack) and there is no scenarios/ folder here"]
    width = max(map(len, [*scenarios, *sweeps]))
    pad = " " * (width + 4)
    lines = ["scenarios (covtrack run NAME; docs/scenarios.md):"]
    lines += [f"  {n:<{width}}  {p}: {_facts(p)}\n{pad}{description(p)}"
              for n, p in scenarios.items()]
    if sweeps:
        lines.append("sweeps (covtrack sweep NAME; docs/reproduction.md):")
        lines += [f"  {n:<{width}}  {p}\n{pad}{description(p)}" for n, p in sweeps.items()]
    return lines


def copy_out(dest: Path) -> list[Path]:
    """Copy the package's scenarios to ``dest`` and its sweeps to ``dest/sweeps`` (a sweep
    names its base as ``../NAME.toml``); the files written.  Nothing is written if any of them
    exists already: a ``ScenarioError`` names the first."""
    src = package_folder()
    if src is None:
        raise ScenarioError(f"--copy: the package data {PACKAGE} is missing (reinstall covtrack)")
    pairs = [(p, dest / p.relative_to(src))
             for p in [*sorted(src.glob("*.toml")), *sorted(src.glob("sweeps/*.toml"))]]
    for _p, to in pairs:
        if to.exists() or to.is_symlink():
            raise ScenarioError(f"--copy {dest}: {to} exists; nothing copied (a new folder, or "
                                "move the file away)")
    if dest.exists() and not dest.is_dir():
        raise ScenarioError(f"--copy {dest}: not a folder; nothing copied")
    for p, to in pairs:
        to.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(p, to)
    return [to for _p, to in pairs]


def add_parser(sub) -> None:
    p = sub.add_parser("scenarios", help="list the shipped scenarios and sweeps (--copy DIR: "
                       "copy them out for editing)",
                       description="List the shipped scenarios with their size and first "
                       "comment line, and the sweeps; or copy them out (--copy DIR) to edit "
                       "them.")
    p.add_argument("--copy", default=None, metavar="DIR",
                   help="copy every shipped scenario to DIR and the sweeps to DIR/sweeps "
                        "(refused if a file would be overwritten)")


def cmd_scenarios(args) -> int:
    if getattr(args, "copy", None) is not None:
        written = copy_out(Path(args.copy))
        sweeps = sum(p.parent.name == "sweeps" for p in written)
        print(f"copied {len(written) - sweeps} scenarios and {sweeps} sweeps to {args.copy} "
              f"(e.g. covtrack run {Path(args.copy) / 'base.toml'})")
        return 0
    for line in listing():
        print(line)
    return 0
