"""Reading the key tables of a docs page, for the tests that hold docs and code to each other."""

from __future__ import annotations

import re
from pathlib import Path


def doc_tables(page: Path, heading: str) -> dict[str, dict[str, list[str]]]:
    """``{section: {key: [other cells]}}`` from the tables of ``page``.

    ``heading`` is a regular expression matching a whole heading line; its first group names the
    section.  A table row is a line starting with ``| `key` ``; a key twice in one section fails.
    """
    tables: dict[str, dict[str, list[str]]] = {}
    current = None
    for line in page.read_text().splitlines():
        head = re.fullmatch(heading, line)
        if head:
            current = tables.setdefault(head.group(1), {})
        elif line.startswith("#"):
            current = None
        elif current is not None and line.startswith("| `"):
            cells = [c.strip() for c in line.strip().strip("|").split("|")]
            key = cells[0].strip("`")
            assert key not in current, f"{page.name}: {key} documented twice"
            current[key] = cells[1:]
    return tables
