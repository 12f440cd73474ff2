"""The package's shape: every package is installed, functions stay readable.

A function's body stays within 40 lines (the house style; ruff's complexity limit is the other
guide).  A module's length is no limit: modules follow the seams of what they hold (one
algorithm, one concept each), and a long one is a reason to look, not to split for length.
"""

from __future__ import annotations

import ast
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE_DIRS = ("covtrack", "common", "runtime", "agent", "target", "supervisor")
MAX_FUNCTION_LINES = 40


def _modules() -> list[Path]:
    return sorted(p for d in PACKAGE_DIRS for p in (ROOT / d).rglob("*.py"))


def _body_lines(fn: ast.FunctionDef | ast.AsyncFunctionDef) -> int:
    """Lines of a function after its docstring."""
    body = fn.body
    has_doc = (len(body) > 1 and isinstance(body[0], ast.Expr)
               and isinstance(body[0].value, ast.Constant) and isinstance(body[0].value.value, str))
    start = body[1].lineno if has_doc else body[0].lineno
    return fn.end_lineno - start + 1


def test_every_package_folder_is_an_installed_package():
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    mapping = cfg["package-dir"]
    listed = set(cfg["packages"])
    found = set()
    for name, folder in mapping.items():
        for init in (ROOT / folder).rglob("__init__.py"):
            rel = init.parent.relative_to(ROOT / folder).parts
            found.add(".".join((name, *rel)))
    assert found == listed, f"pyproject.toml: missing {found - listed}, extra {listed - found}"


@pytest.mark.parametrize("path", _modules(), ids=lambda p: str(p.relative_to(ROOT)))
def test_function_sizes(path):
    src = path.read_text(encoding="utf-8")
    long = [f"{fn.name} ({_body_lines(fn)} lines)" for fn in ast.walk(ast.parse(src))
            if isinstance(fn, ast.FunctionDef | ast.AsyncFunctionDef)
            and _body_lines(fn) > MAX_FUNCTION_LINES]
    assert not long, f"{path}: functions over {MAX_FUNCTION_LINES} lines: {long}"
