"""One TOML validator: read a file, and check and convert its tables into frozen dataclasses.

Scenario files (``common.scenario.schema``) and sweep files (``supervisor.study.sweep_spec``)
both describe their tables as dataclasses and go through ``Reader.build``:

- a key that is not a field of the dataclass is rejected, naming the closest field ("did you
  mean", ``difflib``) and the keys there are;
- a field without a default must be given, except a field holding a table (a dataclass), which
  is built from an empty table when it is left out, so that its own required keys are named;
- each value is checked against the field's type hint and converted: ``bool``, ``int``,
  ``float`` (an integer is accepted and converted; nan and inf are not), ``str``, ``tuple[T,
  ...]`` and ``tuple[A, B]`` from TOML arrays, a dataclass from a TOML table, and unions
  (``X | None``: None is 'not set'; ``int | float | str``: the first member the value fits).

Every failure is one ``ScenarioError`` line ``<file>: <key>: <what is wrong>, got <value>``;
the range and cross-key checks come after, in each format's own module, in the same form.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import tomllib
import types
import typing
from pathlib import Path


class ScenarioError(ValueError):
    """A scenario (or sweep) that cannot be run; the message is one line naming file, key and
    value."""


def one_line(exc: Exception) -> str:
    return " ".join(str(exc).split())


def read_toml(path: str | Path) -> dict:
    """The TOML document at ``path``; a ``ScenarioError`` naming the file if it cannot be read."""
    try:
        return tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ScenarioError(f"{path}: file not found") from None
    except OSError as exc:  # a directory, no permission, ...
        raise ScenarioError(f"{path}: cannot read the file: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{path}: not UTF-8 text (byte {exc.start})") from None
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML: {one_line(exc)}") from None


_SCALAR_NAMES = {bool: "true/false", int: "an integer", float: "a number", str: "a string"}


def _key(prefix: str, name: str) -> str:
    return f"{prefix}.{name}" if prefix else name


def _fits(value, hint) -> bool:
    """Whether ``value`` has the TOML type of ``hint`` (its values are checked by ``coerce``)."""
    if hint is bool:
        return isinstance(value, bool)
    if hint in (int, float):
        allowed = int if hint is int else int | float
        return isinstance(value, allowed) and not isinstance(value, bool)
    if hint is str:
        return isinstance(value, str)
    if typing.get_origin(hint) is tuple:
        return isinstance(value, list | tuple)
    if dataclasses.is_dataclass(hint):
        return isinstance(value, dict)
    raise TypeError(f"unsupported field type {hint}")  # a dataclass this reader cannot fill


def type_name(hint) -> str:
    """``an integer``, ``a list``, ``a table``, ``an integer, a number or a string``."""
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        names = [type_name(a) for a in typing.get_args(hint) if a is not type(None)]
        return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " or " + names[-1]
    if typing.get_origin(hint) is tuple:
        return "a list"
    if dataclasses.is_dataclass(hint):
        return "a table"
    return _SCALAR_NAMES.get(hint, str(hint))


class Reader:
    """Builds the dataclasses of one file's tables; every error names ``src`` and the key.

    ``choices`` maps a key (``targets.formation.kind``) to the words it takes, named when that
    required key is missing.
    """

    def __init__(self, src: str, choices: dict[str, tuple[str, ...]] | None = None):
        self.src, self.choices = src, choices or {}

    def error(self, key: str, text: str) -> ScenarioError:
        return ScenarioError(f"{self.src}: {key}: {text}")

    def table(self, value, key: str) -> dict:
        if not isinstance(value, dict):
            raise self.error(key, f"expected a table, got {value!r}")
        return value

    def build(self, cls, value, prefix: str = ""):
        """An instance of the dataclass ``cls`` from the TOML table ``value`` at ``prefix``."""
        table = self.table(value, prefix)
        fields = dataclasses.fields(cls)
        names = [f.name for f in fields]
        for key in table:
            if key not in names:
                close = difflib.get_close_matches(str(key), names, n=1)
                hint = f"did you mean {_key(prefix, close[0])}? " if close else ""
                raise self.error(_key(prefix, key), f"unknown key (value {table[key]!r}); "
                                 f"{hint}the keys are {', '.join(names)}")
        hints = typing.get_type_hints(cls)
        kwargs = {}
        for f in fields:
            key = _key(prefix, f.name)
            if f.name in table:
                kwargs[f.name] = self.coerce(table[f.name], hints[f.name], key)
            elif dataclasses.is_dataclass(hints[f.name]):
                kwargs[f.name] = self.build(hints[f.name], {}, key)
            elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                choices = self.choices.get(key)
                hint = f" (one of {', '.join(choices)})" if choices else ""
                raise self.error(key, f"required key is missing{hint}")
        return cls(**kwargs)

    def coerce(self, value, hint, key: str):
        """``value`` checked against the type ``hint`` and converted (lists become tuples)."""
        if typing.get_origin(hint) in (typing.Union, types.UnionType):
            args = typing.get_args(hint)
            if value is None and type(None) in args:
                return None
            hint = next((a for a in args if a is not type(None) and _fits(value, a)), hint)
        if typing.get_origin(hint) in (typing.Union, types.UnionType) or not _fits(value, hint):
            raise self.error(key, f"expected {type_name(hint)}, got {value!r}")
        if hint is float:
            if not math.isfinite(value):
                raise self.error(key, f"must be a finite number, got {value!r}")
            return float(value)
        if typing.get_origin(hint) is tuple:
            return self._tuple(value, typing.get_args(hint), key)
        if dataclasses.is_dataclass(hint):
            return self.build(hint, value, key)
        return value

    def _tuple(self, value, args: tuple, key: str) -> tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            args = (args[0],) * len(value)
        elif len(value) != len(args):
            raise self.error(key, f"expected {len(args)} values, got {value!r}")
        pairs = enumerate(zip(value, args, strict=True))
        return tuple(self.coerce(v, a, f"{key}[{n}]") for n, (v, a) in pairs)


def plain(v):
    """``dataclasses.asdict`` output as TOML data: tuples become lists."""
    if isinstance(v, dict):
        return {k: plain(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [plain(x) for x in v]
    return v


def dump_toml(data: dict, header: str) -> str:
    """TOML text of plain ``data`` (nested dicts become ``[a.b]`` tables; None values are left
    out: they mean 'not set'), after the comment line ``# header``."""
    lines = [f"# {header}"]
    _dump_tables(data, [], lines)
    return "\n".join(lines) + "\n"


def _dump_tables(d: dict, path: list[str], lines: list[str]) -> None:
    if path:
        lines.append(f"\n[{'.'.join(path)}]")
    for k, v in d.items():
        if v is not None and not isinstance(v, dict):
            lines.append(f"{k} = {_toml_value(v)}")
    for k, v in d.items():
        if isinstance(v, dict):
            _dump_tables(v, [*path, k], lines)


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int | float):
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        items = (f"{k} = {_toml_value(x)}" for k, x in v.items() if x is not None)
        return "{" + ", ".join(items) + "}"
    raise TypeError(f"cannot write {v!r} as TOML")
