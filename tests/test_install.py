"""The wheel is the whole program: built from the tracked files only, installed into a fresh
virtual environment, run from outside the repository.

The wheel is built from a copy of ``git ls-files`` (a stale ``build/`` or egg-info cannot leak
in) with ``pip wheel --no-deps --no-build-isolation`` (no network).  Each fresh environment is
made with ``python -m venv --without-pip`` from this interpreter's base; its dependencies are
made visible without installing them again: a ``.pth`` file points at a folder of symlinks to
the top-level files of the chosen distributions of this environment (every one but covtrack for
the supervisor host; eclipse-zenoh, numpy, scipy, msgpack and what they require for a robot
host).  Nothing runs with ``PYTHONPATH`` or from the source tree.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import sysconfig
import tomllib
import zipfile
from importlib import metadata
from pathlib import Path

import pytest
from packaging.requirements import Requirement

ROOT = Path(__file__).resolve().parents[1]
SITE = Path(sysconfig.get_paths()["purelib"])
NOT_SHIPPED = ("tests", "benchmarks", "tools")
pytestmark = pytest.mark.integration


def _env(venv: Path) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items()
           if k not in ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV", "PYTHONSTARTUP")}
    env["PATH"] = f"{venv / 'bin'}{os.pathsep}{env.get('PATH', '')}"
    return env


def _run(argv: list, cwd: Path, venv: Path | None = None, timeout: float = 180):
    return subprocess.run([str(a) for a in argv], cwd=cwd, capture_output=True, text=True,
                          timeout=timeout, env=_env(venv) if venv else None)


def _setuptools_builds_wheels() -> bool:
    """setuptools >= 70.1 has bdist_wheel itself; older ones need the wheel package."""
    version = tuple(int(x) for x in re.findall(r"\d+", metadata.version("setuptools"))[:2])
    try:
        metadata.version("wheel")
    except metadata.PackageNotFoundError:
        return version >= (70, 1)
    return True


@pytest.fixture(scope="module")
def work(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("install")


@pytest.fixture(scope="module")
def tracked(work) -> list[str]:
    """The repository's tracked files (``git ls-files``)."""
    res = _run(["git", "-C", ROOT, "ls-files", "-z"], cwd=work)
    if res.returncode != 0:
        pytest.skip("not a git checkout: " + res.stderr.strip())
    return [n for n in res.stdout.split("\0") if n and (ROOT / n).is_file()]


@pytest.fixture(scope="module")
def tree(work, tracked) -> Path:
    """A copy of the tracked files (the wheel is built there; build/ appears in it)."""
    src = work / "src"
    for name in tracked:
        (src / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / name, src / name)
    return src


@pytest.fixture(scope="module")
def wheel(work, tree) -> Path:
    assert _setuptools_builds_wheels(), (
        f"setuptools {metadata.version('setuptools')} cannot build a wheel without the wheel "
        "package: pip install 'setuptools>=70.1'")
    res = _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation",
                "--no-index", "-q", "-w", work / "dist", tree], cwd=work)
    assert res.returncode == 0, res.stderr[-3000:]
    (whl,) = (work / "dist").glob("covtrack-*.whl")
    return whl


def _top_level(dist: metadata.Distribution) -> set[str]:
    """The names a distribution installs at the top of site-packages."""
    return {Path(f).parts[0] for f in dist.files or ()} - {"..", "__pycache__"}


def _requirements(names: list[str]) -> list[metadata.Distribution]:
    """The distributions ``names`` and everything they require (no extras), from this env."""
    todo, seen = list(names), {}
    while todo:
        dist = metadata.distribution(todo.pop())
        key = dist.metadata["Name"].lower().replace("_", "-")
        if key in seen:
            continue
        seen[key] = dist
        for req in map(Requirement, dist.requires or ()):
            if req.marker is None or req.marker.evaluate({"extra": ""}):
                todo.append(req.name)
    return list(seen.values())


def _venv(work: Path, name: str, entries: set[str], whl: Path) -> Path:
    """A fresh venv that sees ``entries`` of this site-packages (symlinks) and has ``whl``."""
    venv, farm = work / name, work / f"{name}-deps"
    _run([sys.executable, "-m", "venv", "--without-pip", venv], cwd=work).check_returncode()
    farm.mkdir()
    for entry in entries:
        (farm / entry).symlink_to(SITE / entry)
    py = venv / "bin" / "python"
    site = _run([py, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], work)
    (Path(site.stdout.strip()) / "covtrack_deps.pth").write_text(f"{farm}\n")
    res = _run([sys.executable, "-m", "pip", "--python", py, "install", "--no-deps",
                "--no-index", "-q", whl], cwd=work)
    assert res.returncode == 0, res.stderr[-3000:]
    return venv


@pytest.fixture(scope="module")
def full(work, wheel) -> Path:
    """The supervisor host: every distribution of this environment but covtrack itself."""
    entries = {e.name for e in SITE.iterdir()
               if not re.match(r"(covtrack|__editable__|__pycache__)", e.name)
               and e.suffix != ".pth"}
    return _venv(work, "full", entries, wheel)


@pytest.fixture(scope="module")
def robot(work, wheel) -> Path:
    """A robot host: the base requirements of the wheel (not the supervisor extra) only."""
    with zipfile.ZipFile(wheel) as z:
        meta = z.read(f"{_dist_info(z)}/METADATA").decode()
    base = [Requirement(r).name for r in re.findall(r"^Requires-Dist: (.+)$", meta, re.M)
            if "extra ==" not in r]
    assert sorted(base) == ["eclipse-zenoh", "msgpack", "numpy", "scipy"]
    entries = set().union(*map(_top_level, _requirements(base)))
    return _venv(work, "robot", entries, wheel)


def _dist_info(z: zipfile.ZipFile) -> str:
    (info,) = {n.split("/")[0] for n in z.namelist() if n.split("/")[0].endswith(".dist-info")}
    return info


def _expected_files(tree: Path, tracked: list[str]) -> tuple[set[str], list[str]]:
    """Every tracked .py file of every tracked folder with an ``__init__.py`` (but tests/ and
    benchmarks/), named as installed through pyproject's package-dir; and the folders that no
    entry of package-dir maps."""
    conf = tomllib.loads((tree / "pyproject.toml").read_text())["tool"]["setuptools"]
    roots = {Path(folder).parts: package for package, folder in conf["package-dir"].items()}
    packages = {Path(n).parent.parts for n in tracked if Path(n).name == "__init__.py"}
    files, unmapped = set(), []
    for name in tracked:
        rel = Path(name).parent.parts
        if Path(name).suffix != ".py" or rel not in packages or rel[0] in NOT_SHIPPED:
            continue
        found = [r for r in roots if rel[:len(r)] == r]
        if not found:
            unmapped.append(name)
            continue
        root = max(found, key=len)
        files.add("/".join([*roots[root].split("."), *rel[len(root):], Path(name).name]))
    return files, unmapped


def test_the_wheel_holds_covtrack_only_and_every_package(wheel, tree, tracked):
    with zipfile.ZipFile(wheel) as z:
        names = set(z.namelist())
        info = _dist_info(z)
        top = z.read(f"{info}/top_level.txt").decode().split()
    assert top == ["covtrack"]
    assert {n.split("/")[0] for n in names} == {"covtrack", info}
    expected, unmapped = _expected_files(tree, tracked)
    assert unmapped == []
    assert len(expected) >= 50 and "covtrack/common/geometry/density.py" in expected
    assert "covtrack/supervisor/output/recorder.py" in expected
    assert sorted(expected - names) == []  # a package missing from pyproject's list fails here
    data = {f"covtrack/scenario_files/{n.removeprefix('scenarios/')}" for n in tracked
            if re.fullmatch(r"scenarios/(sweeps/)?[^/]+\.toml", n)}
    assert len(data) >= 17 and "covtrack/scenario_files/sweeps/velocity.toml" in data
    assert sorted(data - names) == []  # the shipped scenarios and sweeps are package data


def _empty(work: Path, name: str) -> Path:
    cwd = work / name
    cwd.mkdir()
    return cwd


@pytest.mark.plots
def test_the_installed_wheel_runs_from_outside_the_repository(full, work, tree, tracked):
    cwd = _empty(work, "elsewhere")
    where = _run(["python", "-c", "import covtrack, covtrack.supervisor.cli as c; "
                  "print(covtrack.__version__, covtrack.__file__, c.__file__)"], cwd, full)
    version, *files = where.stdout.split()
    assert version == "0.1.0"
    assert all(Path(f).is_relative_to(full) for f in files), files
    assert _run(["covtrack", "--help"], cwd, full).returncode == 0
    assert _run(["covtrack", "--version"], cwd, full).stdout.strip() == "covtrack 0.1.0"
    listed = _run(["covtrack", "scenarios"], cwd, full)
    assert listed.returncode == 0, listed.stderr[-3000:]
    for name in tracked:  # every shipped file by name, found in the installed package
        if re.fullmatch(r"scenarios/(sweeps/)?[^/]+\.toml", name):
            assert f"  {Path(name).stem} " in listed.stdout, name
    assert str(full) in listed.stdout and "6 agents, 12 targets, boundaries" in listed.stdout
    res = _run(["covtrack", "run", "base", "--centralized", "--rerun", "off", "--out",
                cwd / "runs", "--run-id", "w", "--no-progress"], cwd, full)
    assert res.returncode == 0, res.stderr[-3000:]
    steps = (cwd / "runs" / "w" / "steps.jsonl").read_text().splitlines()
    assert [json.loads(line)["step"] for line in steps] == list(range(60))
    assert (cwd / "runs" / "w" / "plots" / "final_layout.png").stat().st_size > 0
    assert sorted(p.name for p in cwd.iterdir()) == ["runs"]  # nothing else written here


def test_the_installed_wheel_copies_its_scenarios_out_and_names_the_closest(full, work, tree):
    cwd = _empty(work, "copy")
    bad = _run(["covtrack", "run", "bse", "--centralized"], cwd, full)
    assert (bad.returncode, bad.stdout) == (2, "")
    assert bad.stderr == "covtrack: error: bse: file not found; did you mean base?\n"
    copied = _run(["covtrack", "scenarios", "--copy", "mine"], cwd, full)
    assert copied.returncode == 0, copied.stderr[-3000:]
    assert copied.stdout.startswith("copied 9 scenarios and 8 sweeps to mine")
    for sub in ("", "sweeps/"):
        names = sorted(p.name for p in (tree / "scenarios" / sub).glob("*.toml"))
        assert sorted(p.name for p in (cwd / "mine" / sub).glob("*.toml")) == names
        for n in names:
            assert (cwd / "mine" / sub / n).read_bytes() == (tree / "scenarios" / sub / n
                                                              ).read_bytes()
    (cwd / "mine" / "base.toml").write_text("# edited\n")
    again = _run(["covtrack", "scenarios", "--copy", "mine"], cwd, full)
    assert again.returncode == 2 and again.stdout == ""
    assert again.stderr == ("covtrack: error: --copy mine: mine/base.toml exists; nothing "
                            "copied (a new folder, or move the file away)\n")
    assert (cwd / "mine" / "base.toml").read_text() == "# edited\n"  # not overwritten
    near = _run(["covtrack", "run", "mine/bse.toml", "--centralized"], cwd, full)
    assert near.returncode == 2
    assert near.stderr == ("covtrack: error: mine/bse.toml: file not found; did you mean base "
                           "or mine/base.toml?\n")


@pytest.mark.slow
def test_the_installed_wheel_runs_a_shipped_scenario_as_processes(full, work):
    cwd = _empty(work, "processes")
    res = _run(["covtrack", "run", "base", "--set", "run.steps=4", "--rerun", "off",
                "--run-id", "d", "--no-progress"], cwd, full, timeout=240)
    assert res.returncode == 0, res.stderr[-3000:]
    summary = json.loads((cwd / "runs" / "d" / "summary.json").read_text())
    assert (summary["outcome"], summary["mode"], summary["steps_completed"]) == (
        "completed", "distributed", 4)


@pytest.mark.slow
def test_the_installed_wheel_sweeps_a_shipped_sweep(full, work):
    cwd = _empty(work, "sweep")
    res = _run(["covtrack", "sweep", "velocity", "--steps", "16", "--no-limit", "--workers", "1",
                "--no-progress"], cwd, full, timeout=600)
    assert res.returncode == 0, res.stderr[-3000:]
    summary = json.loads((cwd / "runs" / "sweeps" / "velocity" / "sweep.json").read_text())
    assert summary["sweep"] == "velocity" and len(summary["cases"]) >= 2
    assert Path(summary["base"]).name == "base.toml" and Path(summary["base"]).is_relative_to(
        full)


API_SCRIPT = """
import json, covtrack
if __name__ == "__main__":
    r = covtrack.simulate("base", {"run.steps": 3}, run_id="a", progress=False)
    mem = covtrack.simulate("base", {"run.steps": 3}, out=None, progress=False)
    s = covtrack.sweep("velocity", steps=4, seeds=[0, 1], workers=1, limit=False,
                       progress=False)
    fig = covtrack.metrics_figure(r)
    try:
        covtrack.simulate("base", loss=1.5)
        bad = None
    except covtrack.UsageError as exc:
        bad = str(exc)
    print(json.dumps({
        "steps": r.summary["steps_completed"], "outcome": r.summary["outcome"],
        "repr": repr(r), "mem": repr(mem), "equal": covtrack.compare(r, mem).equal,
        "metrics": str(r.metrics["connected"].dtype), "rows": len(r.positions),
        "table": [len(s.table), str(s.table["seed"].dtype)], "axes": len(fig.axes),
        "bad": bad}))
"""


@pytest.mark.slow
def test_the_installed_wheel_simulates_a_shipped_scenario_from_python(full, work):
    """Items of the API from the installed wheel, in an empty folder: a run by name, one kept in
    memory, a shipped sweep's table, a comparison, a figure object and a named bad argument."""
    cwd = _empty(work, "api")
    (cwd / "api.py").write_text(API_SCRIPT)
    res = _run(["python", "api.py"], cwd, full, timeout=600)
    assert res.returncode == 0, res.stderr[-3000:]
    got = json.loads(res.stdout.splitlines()[-1])
    assert (got["steps"], got["outcome"], got["equal"]) == (3, "completed", True)
    assert got["repr"].startswith("Run('base', centralized, 3 steps, completed")
    assert got["mem"].endswith("in memory)")
    assert got["metrics"] == "bool" and got["rows"] == 3 * 18  # 6 agents + 12 targets a step
    assert got["table"][0] >= 4 and got["axes"] == 3
    assert got["bad"].startswith("loss: ")
    assert (cwd / "runs" / "a" / "steps.jsonl").is_file()


def test_a_robot_host_runs_its_processes_without_the_supervisor_extra(robot, work, tree):
    cwd = work / "robot-cwd"
    cwd.mkdir()
    probe = _run(["python", "-c", "import covtrack.agent.main, covtrack.target.main, "
                  "covtrack.runtime.router, importlib.util as u; "
                  "print([m for m in ('rerun', 'matplotlib', 'shapely', 'networkx') "
                  "if u.find_spec(m)])"], cwd, robot)
    assert probe.returncode == 0, probe.stderr[-3000:]
    assert probe.stdout.strip() == "[]"
    assert _run(["covtrack", "agent", "--help"], cwd, robot).returncode == 0


def _lines(text: str) -> list[str]:
    return [x for x in text.splitlines() if x.strip()]


@pytest.mark.plots
def test_a_robot_host_runs_without_rerun_and_plots_saying_so_in_one_line(robot, work, tree):
    cwd = work / "robot-run"
    cwd.mkdir()
    shutil.copy(tree / "scenarios" / "base.toml", cwd / "base.toml")
    args = ["covtrack", "run", "base.toml", "--centralized", "--set", "run.steps=3", "--out",
            cwd / "runs", "--no-progress"]
    off = _run([*args, "--run-id", "off", "--rerun", "off"], cwd, robot)
    assert off.returncode == 0, off.stderr[-3000:]
    assert _lines(off.stderr) == [
        "covtrack: matplotlib not installed: no plots (pip install 'covtrack[supervisor]')"]
    summary = json.loads((cwd / "runs" / "off" / "summary.json").read_text())
    assert summary["outcome"] == "completed" and summary["plots"] == []
    assert len((cwd / "runs" / "off" / "steps.jsonl").read_text().splitlines()) == 3
    asked = _run([*args, "--run-id", "asked", "--rerun", "file"], cwd, robot)
    assert asked.returncode == 2
    assert _lines(asked.stderr) == [
        "covtrack: error: --rerun file needs rerun-sdk, which is not installed: "
        "pip install 'covtrack[supervisor]', or --rerun off"]
    assert not (cwd / "runs" / "asked").exists()
    default = _run(["covtrack", "run", "base.toml", "--centralized", "--set", "run.steps=2",
                    "--out", cwd, "--run-id", "d", "--no-progress"], cwd, robot)
    assert default.returncode == 0, default.stderr[-3000:]
    assert _lines(default.stderr) == [
        "covtrack: rerun-sdk and matplotlib not installed: no Rerun recording, no plots "
        "(pip install 'covtrack[supervisor]')"]
    assert sorted(p.name for p in (cwd / "d").iterdir()) == [
        ".lock", "metrics.csv", "plots", "positions.csv", "scenario.toml", "steps.jsonl",
        "summary.json"]
    assert list((cwd / "d" / "plots").iterdir()) == []
