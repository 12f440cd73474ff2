"""Two rules of the tree's shape, checked on the source (ast), imports inside functions included:

- no function anywhere (common, runtime, agent, target, supervisor, covtrack, tests, benchmarks)
  takes more than seven positional parameters (``self`` / ``cls`` of a method aside;
  keyword-only ones are fine): what needs more takes an options object (``RunOptions``);
- ``cli -> api -> run`` is one direction: ``supervisor.run.*`` and ``supervisor.output.*`` never
  import ``covtrack.api`` or ``supervisor.cli*`` (``cli``, ``cli_args``, ``cli_access``), and
  the API (``covtrack/*.py`` but the entry point) never imports ``supervisor.cli*``.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TREE = ("common", "runtime", "agent", "target", "supervisor", "covtrack", "tests", "benchmarks")
MAX_POSITIONAL = 7
CLI = "covtrack.supervisor.cli"  # and cli_args, cli_access: every module whose name starts so


def _files(*folders: str) -> list[Path]:
    return sorted(f for d in folders for f in (ROOT / d).rglob("*.py"))


def long_signatures(source: str) -> list[str]:
    """``name (line N): K positional`` for every function of ``source`` with K > 7."""
    tree = ast.parse(source)
    methods = {id(n) for c in ast.walk(tree) if isinstance(c, ast.ClassDef) for n in c.body}
    out = []
    for node in ast.walk(tree):
        if not isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda):
            continue
        n = len(node.args.posonlyargs) + len(node.args.args)
        static = any(isinstance(d, ast.Name) and d.id == "staticmethod"
                     for d in getattr(node, "decorator_list", []))
        if id(node) in methods and not static:
            n -= 1  # self / cls
        if n > MAX_POSITIONAL:
            out.append(f"{getattr(node, 'name', 'lambda')} (line {node.lineno}): {n} positional")
    return out


def test_no_function_of_the_tree_takes_more_than_seven_positional_parameters():
    files = _files(*TREE)
    assert len(files) > 200 and ROOT / "supervisor/run/launch.py" in files
    bad = {str(f.relative_to(ROOT)): long_signatures(f.read_text()) for f in files}
    assert {f: why for f, why in bad.items() if why} == {}


@pytest.mark.parametrize("source, found", [
    ("def f(a, b, c, d, e, f, g, h): pass", ["f (line 1): 8 positional"]),
    ("def f(a, b, c, d, e, f, g, /, h): pass", ["f (line 1): 8 positional"]),
    ("g = lambda a, b, c, d, e, f, g, h: 0", ["lambda (line 1): 8 positional"]),
    ("class C:\n    def m(self, a, b, c, d, e, f, g): pass", []),
    ("class C:\n    @staticmethod\n    def m(a, b, c, d, e, f, g, h): pass",
     ["m (line 3): 8 positional"]),
    ("def f(a, b, c, d, e, f, g, *, h, i, j): pass", []),
])
def test_the_signature_check_counts_positional_parameters(source, found):
    assert long_signatures(source) == found


def imported_modules(source: str) -> set[str]:
    """Every module ``source`` imports, anywhere in it: ``import a.b``, ``from a import b``
    (both ``a`` and ``a.b``), ``importlib.import_module("a")``."""
    out: set[str] = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            out |= {node.module, *(f"{node.module}.{a.name}" for a in node.names)}
        elif (isinstance(node, ast.Call) and node.args and isinstance(node.args[0], ast.Constant)
              and isinstance(node.args[0].value, str)
              and getattr(node.func, "attr", getattr(node.func, "id", None)) == "import_module"):
            out.add(node.args[0].value)
    return out


def backward_imports(source: str, forbidden: tuple[str, ...]) -> list[str]:
    return sorted(m for m in imported_modules(source)
                  if any(m == f or m.startswith(f) for f in forbidden))


def test_run_and_output_never_import_the_api_or_the_cli():
    files = _files("supervisor/run", "supervisor/output")
    assert ROOT / "supervisor/run/launch.py" in files and len(files) > 25
    bad = {str(f.relative_to(ROOT)): backward_imports(f.read_text(), ("covtrack.api", CLI))
           for f in files}
    assert {f: m for f, m in bad.items() if m} == {}


def test_the_api_never_imports_the_cli():
    files = [f for f in _files("covtrack") if f.name != "entry.py"]  # the entry point picks one
    assert ROOT / "covtrack/api.py" in files and ROOT / "covtrack/results.py" in files
    assert {f.name: backward_imports(f.read_text(), (CLI,)) for f in files} \
        == {f.name: [] for f in files}


def test_the_cli_reaches_the_runners_through_the_api():
    """The direction exists: cli imports api, api imports run (else the checks above say
    nothing)."""
    assert "covtrack.api" in imported_modules((ROOT / "supervisor/cli.py").read_text())
    assert any(m.startswith("covtrack.supervisor.run.")
               for m in imported_modules((ROOT / "covtrack/api.py").read_text()))


@pytest.mark.parametrize("source", [
    "def f():\n    from covtrack.api import execute",
    "import covtrack.api",
    "from covtrack import api",
    "def f():\n    from covtrack.supervisor.cli_args import FAULT_FLAGS",
    "import importlib\nimportlib.import_module('covtrack.supervisor.cli')",
])
def test_the_import_check_sees_lazy_and_indirect_forms(source):
    assert backward_imports(source, ("covtrack.api", CLI)) != []
