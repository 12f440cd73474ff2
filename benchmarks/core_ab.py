"""A/B of the centralised step against another revision: ``bench_core --against REV``.

The other revision's source is unpacked (``git archive``) into a temporary folder and mapped as
the ``covtrack`` package on PYTHONPATH; the *current* benchmark code times both (so the two
runs time the same cases the same way).  The runs alternate A B B A (one subprocess each), so
both see the same machine minutes; the table gives, per case, the median over the runs of the
run medians, and the ratio after/before.
"""

from __future__ import annotations

import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FOLDERS = ("common", "runtime", "agent", "target", "supervisor")


def unpack(rev: str, into: Path) -> Path:
    """The package tree of ``rev`` as PYTHONPATH entry (covtrack/ + the mapped folders)."""
    src, pkg = into / "src", into / "pkg"
    src.mkdir()
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", rev], check=True,
                             capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(src)], input=archive, check=True)
    shutil.copytree(src / "covtrack", pkg / "covtrack")
    for name in FOLDERS:
        (pkg / "covtrack" / name).symlink_to(src / name, target_is_directory=True)
    return pkg


def tree_env(pythonpath: str | None, **extra: str) -> dict[str, str]:
    """This process's environment for a subprocess that imports the tree at ``pythonpath``
    (an :func:`unpack` result), or this checkout's with None; ``extra`` variables added."""
    env = dict(os.environ, **extra)
    env.pop("PYTHONPATH", None)
    if pythonpath:
        env["PYTHONPATH"] = pythonpath
    return env


def _one(pythonpath: str | None, quick: bool, cwd: Path) -> dict:
    env = tree_env(pythonpath)
    cmd = [sys.executable, str(ROOT / "benchmarks" / "bench_core.py"), "--table-json"]
    out = subprocess.run(cmd + (["--quick"] if quick else []), env=env, cwd=cwd, check=True,
                         capture_output=True, text=True).stdout
    return json.loads(out)


def ab_against(rev: str, quick: bool, rounds: int = 2) -> list[str]:
    with tempfile.TemporaryDirectory(prefix="covtrack-ab-") as tmp:
        pkg = unpack(rev, Path(tmp))
        got: dict[str, list[dict]] = {"before": [], "after": []}
        for _ in range(rounds):
            for label in ("before", "after", "after", "before"):
                got[label].append(_one(str(pkg) if label == "before" else None, quick,
                                       Path(tmp)))
    for label, runs in got.items():  # the subprocesses did import the tree they were meant to
        want = str(Path(tmp)) if label == "before" else str(ROOT)
        assert all(r["package"].startswith(want) for r in runs), (label, runs[0]["package"])
    rows = [f"| case | agents | before ({rev}) median ms | after median ms | after/before "
            "| before CPU ms | after CPU ms | after/before CPU |",
            "|---|---:|---:|---:|---:|---:|---:|---:|"]
    for k, case in enumerate(got["after"][0]["cases"]):
        med = {label: [statistics.median([r["cases"][k][key] for r in runs])
                       for key in ("wall", "cpu")] for label, runs in got.items()}
        (bw, bc), (aw, ac) = med["before"], med["after"]
        rows.append(f"| {case['case']} | {case['n']} | {bw:.2f} | {aw:.2f} | {aw / bw:.2f} | "
                    f"{bc:.2f} | {ac:.2f} | {ac / bc:.2f} |")
    return rows
