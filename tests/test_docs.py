"""The docs speak of the project as it is, and the layout map is the tree's.

1. README.md, docs/*.md and the comments and docstrings of the source (Python, the Makefile,
   the Dockerfile, the compose file, .ci/ and tools/ scripts) name no work session and no issue
   of this project by number, and list nothing tried and dropped (the patterns: HISTORY): that
   is history, which goes in commit messages.  An upstream bug is cited as ``owner/repo#N``
   or by its URL.
2. The layout map of docs/architecture.md equals what ``tools.layout_map`` makes from the tree;
   when it does not, the failure prints the command that regenerates it.
"""

from __future__ import annotations

import ast
import io
import re
import tokenize
from pathlib import Path

import pytest

from tools import layout_map

ROOT = Path(__file__).resolve().parents[1]
PY_FOLDERS = ("covtrack", "common", "runtime", "agent", "target", "supervisor", "tests",
              "benchmarks", "tools", "examples")
HASH_COMMENTED = ("Makefile", "Dockerfile", "docker-compose.yml", ".ci/run", "tools/*.sh")
HISTORY = re.compile(
    r"\bsessions?\s+\d+"                # "session" or "sessions" then a number
    r"|\bissues?[\s-]+#?\d+"            # "issue", "issues", "issue-", "issue #" then a number
    r"|\btried\s+in\b|\bnot\s+kept\b",
    re.IGNORECASE)
# Text that matches HISTORY but is a true reference: (file, the matching text).  Keep it short.
ALLOWED: frozenset[tuple[str, str]] = frozenset()


def history(text: str) -> list[str]:
    """The matches of HISTORY in one line of text."""
    return [m.group(0) for m in HISTORY.finditer(text)]


def _docstrings(src: str) -> list[tuple[int, str]]:
    """(first line, text) of every module, class and function docstring."""
    out = []
    for node in ast.walk(ast.parse(src)):
        if isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef):
            body = node.body
            if (body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant)
                    and isinstance(body[0].value.value, str)):
                out.append((body[0].lineno, body[0].value.value))
    return out


def python_prose(src: str) -> list[tuple[int, str]]:
    """(line, text) of a Python source's comments and docstring lines."""
    tokens = tokenize.generate_tokens(io.StringIO(src).readline)
    lines = [(tok.start[0], tok.string) for tok in tokens if tok.type == tokenize.COMMENT]
    for first, doc in _docstrings(src):
        lines += [(first + i, line) for i, line in enumerate(doc.splitlines())]
    return lines


def hash_prose(src: str) -> list[tuple[int, str]]:
    """(line, text) of the '#' comments of a Makefile, Dockerfile, YAML or shell file."""
    return [(n, line[line.index("#"):]) for n, line in enumerate(src.splitlines(), 1)
            if "#" in line]


def _sources() -> list[tuple[Path, list[tuple[int, str]]]]:
    out = []
    for doc in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        out.append((doc, list(enumerate(doc.read_text(encoding="utf-8").splitlines(), 1))))
    for folder in PY_FOLDERS:
        for path in sorted((ROOT / folder).rglob("*.py")):
            out.append((path, python_prose(path.read_text(encoding="utf-8"))))
    for pattern in HASH_COMMENTED:
        for path in sorted(ROOT.glob(pattern)):
            out.append((path, hash_prose(path.read_text(encoding="utf-8"))))
    return out


def findings() -> list[str]:
    """'file:line: match: text' for every line of history in the docs and the source's prose."""
    found = []
    for path, lines in _sources():
        rel = path.relative_to(ROOT).as_posix()
        for n, text in lines:
            for match in history(text):
                if (rel, match) not in ALLOWED:
                    found.append(f"{rel}:{n}: {match!r}: {text.strip()[:100]}")
    return found


def test_the_docs_and_the_source_prose_hold_no_history():
    found = findings()
    if found:
        pytest.fail("history in docs or comments (it belongs in commit messages; cite an "
                    "upstream bug as owner/repo#N):\n" + "\n".join(found), pytrace=False)


@pytest.mark.parametrize("text", [
    "Until session 8 they also sent", "sessions 10 and 11", "Tried in session 13",
    "the targets of issue 12", "see issue #12", "the first issue-12 change", "issues 14-16",
    "Peers instead of clients (not kept)", "SESSION 9 ran on another VM", "tried in a prototype",
])
def test_history_is_found(text):
    assert history(text)


@pytest.mark.parametrize("text", [
    "moby/moby#43286", "eclipse-zenoh/zenoh#1234", "https://github.com/moby/moby/issues/43286",
    "each robot opens its own session", "a session-local put", "the tree is kept",
    "the keys kept in order", "an issue with 1 s leases is not raised",
])
def test_references_and_plain_words_are_not_history(text):
    assert history(text) == []


def test_comments_and_docstrings_are_read_but_code_is_not():
    src = ('"""Module: see session 3."""\n'
           'X = "issue 4 in a string is code, not prose"\n'
           'def f():\n'
           '    """Tried in a branch."""\n'
           '    return 1  # not kept\n')
    prose = python_prose(src)
    assert sorted((n, history(t)) for n, t in prose if history(t)) == [
        (1, ["session 3"]), (4, ["Tried in"]), (5, ["not kept"])]
    assert hash_prose("all:\n\techo hi  # issue 7\n") == [(2, "# issue 7")]


def test_the_layout_map_is_the_trees():
    on_page, from_tree = layout_map.current()
    if on_page != from_tree:
        pytest.fail(f"{layout_map.DOC}: the layout map differs from the tree; run "
                    f"`{layout_map.COMMAND}` (or `make docs`):\n"
                    + "\n".join(layout_map.differences(on_page, from_tree)), pytrace=False)


def _tree(root: Path, modules: dict[str, str], page: str) -> None:
    for rel, src in modules.items():
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        (root / rel).write_text(src)
    (root / "docs").mkdir()
    (root / layout_map.DOC).write_text(page)


def test_a_new_module_makes_the_map_differ_until_written(tmp_path):
    page = f"# Layout\n\n{layout_map.BEGIN}\n{layout_map.END}\n\nAfter.\n"
    _tree(tmp_path, {"common/a.py": '"""Alpha (paper Sec. 2). More."""\n'}, page)
    assert layout_map.write(tmp_path) is True
    on_page, from_tree = layout_map.current(tmp_path)
    assert on_page == from_tree
    assert "| `common/a.py` | Alpha (paper Sec. 2). |" in on_page
    (tmp_path / "runtime").mkdir()
    (tmp_path / "runtime/b.py").write_text('"""Beta, e.g. a router. Two."""\n')
    on_page, from_tree = layout_map.current(tmp_path)
    assert layout_map.differences(on_page, from_tree) == [
        "+ | `runtime/b.py` | Beta, e.g. a router. |"]
    assert layout_map.write(tmp_path) is True and layout_map.write(tmp_path) is False
    text = (tmp_path / layout_map.DOC).read_text()
    assert text.startswith("# Layout\n\n") and text.endswith(f"{layout_map.END}\n\nAfter.\n")


def test_a_module_without_a_docstring_or_markers_is_a_clear_error(tmp_path):
    _tree(tmp_path, {"agent/x.py": "X = 1\n"}, f"{layout_map.BEGIN}\n{layout_map.END}\n")
    with pytest.raises(layout_map.MapError, match=r"agent/x.py: no module docstring"):
        layout_map.current(tmp_path)
    (tmp_path / "agent/x.py").write_text('"""X."""\n')
    (tmp_path / layout_map.DOC).write_text("no markers\n")
    with pytest.raises(layout_map.MapError, match=r"docs/architecture.md: the marker line .* "
                                                  r"must appear exactly once \(found 0\)"):
        layout_map.current(tmp_path)


def test_the_check_command_names_the_command_to_run(tmp_path, capsys):
    _tree(tmp_path, {"target/t.py": '"""Tee."""\n'}, f"{layout_map.BEGIN}\n{layout_map.END}\n")
    assert layout_map.main(["--check"], root=tmp_path) == 1
    err = capsys.readouterr().err
    assert f"run `{layout_map.COMMAND}`" in err and "+ | `target/t.py` | Tee. |" in err
