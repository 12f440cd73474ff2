"""Figure titles that name the run: its scenario and the parameters it was run with.

The headline is ``<scenario name>: <method>, N = <n> agents, <m> targets, s = .. m, r = .. m``
from summary.json's ``params`` block (``rundir.summary_params``: the s actually used, with the
requested one when r < 2s reduced it) and ``run.name`` of the run's ``scenario.toml``.

The second line lists the keys whose values differ from the scenario's base file, when that is
knowable: ``scenario.toml`` records the file it came from in its first line (``# ... (from
scenarios/base.toml)``, ``schema.dumps``); if that file can still be read (the path is relative to
the working directory of the run), both are loaded and compared key by key (``schema.to_dict``);
``run.name`` is left out (the headline names it).  A base file that moved or changed since the
run gives no line or a wrong one; nothing else is guessed.
"""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

from covtrack.common.scenario import schema as scn

SOURCE_LINE = re.compile(r"^# covtrack scenario, .*\(from (?P<src>.+)\)\s*$")
MAX_CHANGES = 6
LONG_VALUE = 24
WIDTH = 76  # [characters] of a title line


def headline(name: str | None, params: dict) -> str:
    """``base: boundaries, N = 6 agents, 12 targets, s = 3 m, r = 6 m``."""
    parts = [str(params.get("method", "?"))]
    if "n_agents" in params:
        parts.append(f"N = {params['n_agents']} agents")
    if "n_targets" in params:
        parts.append(f"{params['n_targets']} targets")
    s = f"s = {float(params['sensing_radius_m']):g} m"
    if params.get("sensing_reduced"):
        s += f" (r/2; {float(params['sensing_radius_requested_m']):g} m asked)"
    parts.append(s)
    if "comm_radius_m" in params:
        parts.append(f"r = {float(params['comm_radius_m']):g} m")
    return f"{name}: " * bool(name) + ", ".join(parts)


def scenario_name(run_dir: Path) -> str | None:
    """``run.name`` of the run's scenario.toml (None if there is none to read)."""
    try:
        raw = tomllib.loads((Path(run_dir) / "scenario.toml").read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return None
    name = raw.get("run", {}).get("name")
    return str(name) if name is not None else None


def base_source(run_dir: Path) -> str | None:
    """The scenario file the run was loaded from, as its scenario.toml's first line says."""
    try:
        with open(Path(run_dir) / "scenario.toml", encoding="utf-8") as f:
            first = f.readline()
    except (OSError, UnicodeDecodeError):
        return None
    m = SOURCE_LINE.match(first)
    return m.group("src") if m else None


def _flat(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}."))
        elif v is not None:
            out[f"{prefix}{k}"] = v
    return out


def changes_from_base(run_dir: Path) -> tuple[str, dict] | None:
    """(base file, {key: value in the run}) of the keys that differ; None if not knowable."""
    src = base_source(run_dir)
    if src is None or not Path(src).is_file():
        return None
    try:
        run = scn.load(Path(run_dir) / "scenario.toml")
        base = scn.load(src)
    except scn.ScenarioError:
        return None
    a, b = _flat(scn.to_dict(run)), _flat(scn.to_dict(base))
    keys = sorted(k for k in a.keys() | b.keys() if a.get(k) != b.get(k) and k != "run.name")
    return src, {k: a.get(k) for k in keys}


def _value(v) -> str:
    if isinstance(v, float):
        return f"{v:g}"
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{...}"
    return str(v)


def _show(v) -> str:
    """A value as short text; a long one (e.g. a list of positions) as ``(changed)``."""
    text = _value(v) if v is not None else "(unset)"
    return text if len(text) <= LONG_VALUE else "(changed)"


def changes_line(run_dir: Path | None) -> str | None:
    """``changed from scenarios/base.toml: run.steps = 5``, or None if unknown."""
    found = changes_from_base(run_dir) if run_dir is not None else None
    if found is None:
        return None
    src, diff = found
    if not diff:
        return f"as in {Path(src).name}"
    items = [f"{k} = {_show(v)}" for k, v in list(diff.items())[:MAX_CHANGES]]
    if len(diff) > MAX_CHANGES:
        items.append(f"+{len(diff) - MAX_CHANGES} more")
    return f"changed from {Path(src).name}: " + ", ".join(items)


def run_title(run_dir: Path | None, params: dict) -> str:
    """The headline and, when knowable, the changes line, each wrapped at ``WIDTH`` characters
    (a figure's width: 7 in at 10.8 pt, a suptitle)."""
    name = scenario_name(run_dir) if run_dir is not None else None
    head = headline(name, params)
    if name and len(head) > WIDTH:  # a long name (a sweep case's) on a line of its own
        head = f"{name}:\n{head[len(name) + 2:]}"
    lines = [*head.splitlines(), changes_line(run_dir)]
    return "\n".join(_wrap(line) for line in lines if line)


def _wrap(line: str, width: int = WIDTH) -> str:
    """``line`` broken after its commas (not those inside ``[...]``) only, so that no line
    ends inside ``r = 6 m`` or ``[0.35, 0]``."""
    out: list[str] = []
    for part in re.split(r", (?![^\[]*\])", line):
        if out and len(out[-1]) + 2 + len(part) <= width:
            out[-1] += ", " + part
        else:
            if out:
                out[-1] += ","
            out.append(part)
    return "\n".join(out)
