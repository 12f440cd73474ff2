"""common/ is pure: no zenoh, rerun, wall-clock or printing (docs/architecture.md)."""

import ast
from pathlib import Path

COMMON = Path(__file__).resolve().parents[1] / "common"
FORBIDDEN_MODULES = {"zenoh", "rerun", "time", "datetime", "socket", "threading"}


def _imports(tree: ast.AST):
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            yield from (a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            yield node.module.split(".")[0]


def test_common_imports_no_io_modules():
    files = sorted(COMMON.glob("*.py"))
    assert len(files) >= 10
    for f in files:
        bad = set(_imports(ast.parse(f.read_text()))) & FORBIDDEN_MODULES
        assert not bad, f"{f.name} imports {bad}"


def test_common_never_prints():
    for f in sorted(COMMON.glob("*.py")):
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Name):
                assert node.func.id != "print", f"{f.name}:{node.lineno} calls print"
