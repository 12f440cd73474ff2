"""Import rules of the layers, checked on what Python really loads, not on what the files say.

- ``covtrack.common`` (every module, subpackages included) loads none of zenoh, rerun,
  matplotlib, ``covtrack.runtime``, ``covtrack.supervisor``; no file of it imports a clock,
  threads or sockets, calls a clock function or prints.
- ``covtrack.runtime`` loads nothing of ``covtrack.supervisor``, rerun or matplotlib.
- The robot processes (``covtrack.agent.main``, ``covtrack.target.main``) load none of rerun,
  matplotlib, networkx, shapely, ``covtrack.supervisor``, dask, distributed, pyarrow; the target
  loads no numpy or scipy, the agent no scipy (``scipy.special`` is imported where the
  importance centroid needs it).
- The CLI, the API and the sweep module load no dask, distributed or pyarrow (``--dask`` does).
- Nothing loads Cyclone DDS or the mcap libraries (``DDS``) unless ROS 2 is asked for: not the
  robot processes, started; not the command line, the runners and the API; not a run.
- The processes of a run (``covtrack agent``, ``target``, ``router``), forked by the fork server
  or started as ``python -m covtrack agent ...``, load nothing of ``covtrack.supervisor``, no
  pandas, matplotlib, rerun, networkx, shapely or Cyclone DDS (a run without ROS 2): each
  writes its own ``sys.modules`` as it ends (``COVTRACK_MODULES_DIR``, ``runtime.process_cli``),
  so a forked robot is probed with what it inherited from the fork server.

Each module is imported in a fresh interpreter and ``sys.modules`` is inspected afterwards, so an
indirect import or ``importlib.import_module("zenoh")`` counts as much as ``import zenoh``.
"""

from __future__ import annotations

import ast
import importlib
import json
import pkgutil
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
COMMON = ROOT / "common"
GUI = ("rerun", "matplotlib")
DDS = ("cyclonedds", "mcap", "mcap_ros2")
ROBOT_FORBIDDEN = (*GUI, "networkx", "shapely", "covtrack.supervisor", "dask", "distributed",
                   "pyarrow", *DDS)
# modules that give access to a clock, threads or the network: none in the pure core
IMPURE_MODULES = {"zenoh", "rerun", "matplotlib", "time", "datetime", "socket", "threading",
                  "asyncio", "sched"}
CLOCK_FUNCTIONS = {"time", "time_ns", "monotonic", "monotonic_ns", "perf_counter",
                   "perf_counter_ns", "process_time", "clock_gettime", "clock_gettime_ns",
                   "now", "utcnow", "today"}
_PROBE = ("import importlib, json, sys; importlib.import_module(sys.argv[1]); "
          "print(json.dumps(sorted(sys.modules)))")


def modules_of(package: str) -> list[str]:
    """The package and every module below it (pkgutil.walk_packages, subpackages included)."""
    pkg = importlib.import_module(package)
    return [package, *(m.name for m in pkgutil.walk_packages(pkg.__path__, package + "."))]


def loaded_by(module: str, cwd: Path = ROOT) -> set[str]:
    """``sys.modules`` of a fresh interpreter (started in ``cwd``) after ``import module``."""
    res = subprocess.run([sys.executable, "-c", _PROBE, module], capture_output=True, text=True,
                         timeout=120, cwd=cwd)
    assert res.returncode == 0, f"import {module} failed:\n{res.stderr[-2000:]}"
    return set(json.loads(res.stdout))


def forbidden_loads(modules: list[str], forbidden: tuple[str, ...]) -> dict[str, list[str]]:
    """For each module whose import loads a forbidden package (or a submodule of one): which."""
    with ThreadPoolExecutor(max_workers=4) as pool:
        loads = dict(zip(modules, pool.map(loaded_by, modules), strict=True))
    bad = {}
    for module, names in loads.items():
        hits = sorted(f for f in forbidden
                      if f in names or any(n.startswith(f + ".") for n in names))
        if hits:
            bad[module] = hits
    return bad


def test_every_module_of_common_is_found():
    found = modules_of("covtrack.common")
    files = sorted(COMMON.rglob("*.py"))
    assert len(found) == len(files) >= 20
    for sub in ("geometry.density", "control.lloyd", "protocol.ghs", "scenario.schema"):
        assert f"covtrack.common.{sub}" in found


def test_common_loads_no_zenoh_gui_runtime_or_supervisor():
    bad = forbidden_loads(modules_of("covtrack.common"),
                          ("zenoh", *GUI, "covtrack.runtime", "covtrack.supervisor"))
    assert bad == {}


def test_runtime_loads_no_supervisor_and_no_gui():
    bad = forbidden_loads(modules_of("covtrack.runtime"), ("covtrack.supervisor", *GUI))
    assert bad == {}


def test_robot_processes_load_no_gui_graph_or_geometry_libraries():
    bad = forbidden_loads(["covtrack.agent.main", "covtrack.target.main"], ROBOT_FORBIDDEN)
    assert bad == {}


def test_the_cli_and_the_sweep_load_no_dask_until_asked():
    """dask, distributed and pyarrow are loaded by ``covtrack sweep --dask`` (and pyarrow for a
    large sweep's Parquet table) only: not by the CLI, the API or the sweep module."""
    mods = ["covtrack", "covtrack.supervisor.cli", "covtrack.supervisor.study.sweep"]
    assert forbidden_loads(mods, ("dask", "distributed", "pyarrow")) == {}


def test_target_loads_no_numpy_or_scipy_and_the_agent_no_scipy():
    assert forbidden_loads(["covtrack.target.main"], ("numpy", "scipy")) == {}
    assert forbidden_loads(["covtrack.agent.main"], ("scipy",)) == {}


@pytest.mark.parametrize("module, loads", [
    ("covtrack.common.protocol.messages", "msgpack"),
    ("covtrack.runtime.bus", "zenoh"),
])
def test_the_probe_sees_indirect_imports(module, loads):
    """The guard itself: a package loaded by a module that this one imports is seen."""
    assert forbidden_loads([module], (loads, "networkx")) == {module: [loads]}


def test_the_probe_sees_importlib(tmp_path):
    (tmp_path / "sneaky.py").write_text("import importlib\nimportlib.import_module('msgpack')\n")
    assert "msgpack" in loaded_by("sneaky", cwd=tmp_path)
    assert "msgpack" not in loaded_by("json", cwd=tmp_path)


def _imports(tree: ast.AST):
    """Top-level names of every import, also ``importlib.import_module("x")`` and
    ``__import__("x")`` with a literal name."""
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            yield from (a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            yield node.module.split(".")[0]
        elif (isinstance(node, ast.Call) and node.args
              and isinstance(node.args[0], ast.Constant) and isinstance(node.args[0].value, str)
              and _name(node.func) in ("import_module", "__import__")):
            yield node.args[0].value.split(".")[0]


def _name(func: ast.expr) -> str | None:
    if isinstance(func, ast.Name):
        return func.id
    return func.attr if isinstance(func, ast.Attribute) else None


def _common_files() -> list[Path]:
    files = sorted(COMMON.rglob("*.py"))
    assert len(files) >= 20 and COMMON / "geometry" / "density.py" in files
    return files


def impurities(source: str) -> list[str]:
    """What makes a source file impure: imports of IMPURE_MODULES, calls of a clock function
    (``time.x()``, ``datetime.now()``, ``os.clock_gettime()``, a bare ``perf_counter()``) and
    ``print``."""
    tree = ast.parse(source)
    found = [f"imports {n}" for n in _imports(tree) if n in IMPURE_MODULES]
    for node in ast.walk(tree):
        if not isinstance(node, ast.Call):
            continue
        name = _name(node.func)
        if name == "print":
            found.append(f"line {node.lineno}: print")
        elif name in CLOCK_FUNCTIONS:
            found.append(f"line {node.lineno}: calls {name}()")
    return found


def test_common_reads_no_clock_opens_no_socket_and_never_prints():
    bad = {str(f.relative_to(ROOT)): impurities(f.read_text()) for f in _common_files()}
    assert {f: why for f, why in bad.items() if why} == {}


@pytest.mark.parametrize("source, why", [
    ("import time", "imports time"),
    ("from datetime import datetime", "imports datetime"),
    ("import importlib\nimportlib.import_module('zenoh.ext')", "imports zenoh"),
    ("def f(clock):\n    return clock.monotonic()", "line 2: calls monotonic()"),
    ("from os import clock_gettime\nclock_gettime(1)", "line 2: calls clock_gettime()"),
    ("print('x')", "line 1: print"),
])
def test_the_source_check_catches_each_kind(source, why):
    assert why in impurities(source)


_ROBOT_START = """
import json, sys
from covtrack.runtime.session import client_config
kind, path = sys.argv[1], sys.argv[2]
if kind == "agent":
    from covtrack.agent.main import AgentConfig as Config, main
else:
    from covtrack.target.main import TargetConfig as Config, main
try:  # the scenario is loaded, then the session fails to connect: nobody listens on port 1
    main(Config("purity", 0, path), client_config(["tcp/127.0.0.1:1"], timeout_ms=300))
except ConnectionError:
    pass
print(json.dumps(sorted(sys.modules)))
"""


def _started_robot_loads(kind: str, path: Path) -> set[str]:
    res = subprocess.run([sys.executable, "-c", _ROBOT_START, kind, str(path)],
                         capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert res.returncode == 0, res.stderr[-2000:]
    return set(json.loads(res.stdout.splitlines()[-1]))


def _team_of_100(tmp_path: Path) -> Path:
    """The base scenario with 100 agents laid out 2.5 m apart (connected at r = 6 m)."""
    text = (ROOT / "scenarios/base.toml").read_text()
    start = text.index("positions = ")
    path = tmp_path / "team.toml"
    path.write_text(text[:start] + "count = 100\nlayout_spacing_m = 2.5\n"
                    + text[text.index("\n", start) + 1:])
    return path


@pytest.mark.parametrize("kind", ["agent", "target"])
def test_a_robot_of_a_large_team_loads_no_scipy(kind, tmp_path):
    """Above 64 agents the start layout's connectivity check builds a k-d tree (scipy.spatial);
    that check is the supervisor's, so a robot process that loads its scenario does not."""
    from covtrack.common.scenario.schema import load

    path = _team_of_100(tmp_path)
    assert load(path).n_agents == 100  # a valid, connected team
    names = _started_robot_loads(kind, path)
    assert "covtrack.common.scenario.schema" in names  # the scenario was loaded
    assert not any(n == "scipy" or n.startswith("scipy.") for n in names)


def test_the_supervisors_load_of_a_large_team_uses_the_k_d_tree(tmp_path):
    """The probe above can fail: the full check (``load``) does load scipy.spatial."""
    code = ("import sys; from covtrack.common.scenario.schema import load; "
            f"load({str(_team_of_100(tmp_path))!r}); print('scipy.spatial' in sys.modules)")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120, cwd=ROOT)
    assert res.stdout.strip() == "True", res.stderr[-2000:]


@pytest.mark.parametrize("kind", ["agent", "target"])
def test_a_started_robot_without_ros2_loads_no_dds(kind):
    names = _started_robot_loads(kind, ROOT / "scenarios/base.toml")
    assert "covtrack.common.scenario.schema" in names
    assert [n for n in names if n.split(".")[0] in DDS] == []


def test_the_command_line_runners_and_api_load_no_dds():
    modules = ["covtrack.supervisor.cli", "covtrack.supervisor.run.launch",
               "covtrack.supervisor.run.central", "covtrack.api", "covtrack.supervisor.ros2.cli",
               "covtrack.common.scenario.ros2_names", "covtrack.runtime.ros2.commands",
               "covtrack.runtime.process_cli", "covtrack.runtime.ros2.cli"]
    assert forbidden_loads(modules, DDS) == {}


def test_a_run_without_ros2_loads_no_dds(tmp_path):
    code = ("import json, sys; from covtrack.supervisor.cli import main; "
            f"code = main(['run', 'base', '--centralized', '--set', 'run.steps=2', '--out', "
            f"{str(tmp_path)!r}, '--rerun', 'off', '--no-progress']); "
            "print(json.dumps([code, sorted(sys.modules)]))")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120, cwd=ROOT)
    code, names = json.loads(res.stdout.splitlines()[-1])
    assert code == 0 and "covtrack.supervisor.run.central" in names
    assert [n for n in names if n.split(".")[0] in DDS] == []


def test_the_dds_probe_sees_the_mirror():
    """The guard itself: the mirror's module does load Cyclone DDS."""
    pytest.importorskip("cyclonedds")
    assert forbidden_loads(["covtrack.supervisor.ros2.mirror"], DDS) == {
        "covtrack.supervisor.ros2.mirror": ["cyclonedds"]}


# --- the processes of a run, probed from inside (runtime.process_cli: COVTRACK_MODULES_DIR) ---
PROCESS_FORBIDDEN = ("covtrack.supervisor", "pandas", "matplotlib", "rerun", "networkx",
                     "shapely", *DDS)
CLI = [sys.executable, "-m", "covtrack"]


def _probed(folder: Path) -> dict[str, set[str]]:
    """``{file stem: modules}`` of every probe file a process wrote into ``folder``."""
    return {p.stem: set(json.loads(p.read_text())) for p in sorted(folder.glob("*.json"))}


def _hits(names: set[str]) -> list[str]:
    return sorted(n for n in names if any(n == f or n.startswith(f + ".")
                                          for f in PROCESS_FORBIDDEN))


def _probe_env(folder: Path, launcher: str) -> dict[str, str]:
    import os

    folder.mkdir(exist_ok=True)
    return {**os.environ, "COVTRACK_MODULES_DIR": str(folder), "COVTRACK_LAUNCHER": launcher,
            "COVTRACK_PLOTS": "off"}


def _run_probed(tmp_path: Path, launcher: str) -> dict[str, set[str]]:
    """A real distributed run of base (2 steps); the modules of each of its processes."""
    folder = tmp_path / "modules"
    res = subprocess.run([*CLI, "run", str(ROOT / "scenarios/base.toml"), "--set", "run.steps=2",
                          "--out", str(tmp_path / "runs"), "--rerun", "off", "--no-progress"],
                         env=_probe_env(folder, launcher), capture_output=True, text=True,
                         timeout=240, cwd=tmp_path)
    assert res.returncode == 0, res.stderr[-2000:]
    probed = _probed(folder)
    kinds = sorted(stem.split("-")[0] for stem in probed)
    assert kinds == ["agent"] * 6 + ["router"] + ["target"] * 12  # every process of the run
    return probed


@pytest.mark.integration
def test_the_forked_processes_of_a_run_load_nothing_of_the_supervisor(tmp_path):
    """The fork server's children inherit its modules: probed in the children themselves."""
    probed = _run_probed(tmp_path, "fork")
    for stem, names in probed.items():
        # the fork server (run as __main__) imports forkclient; a spawned robot does not
        assert "covtrack.runtime.forkclient" in names, stem
        assert _hits(names) == [], stem
    agent = next(names for stem, names in probed.items() if stem.startswith("agent"))
    assert {"covtrack.agent.main", "zenoh", "numpy"} <= agent  # a robot that really ran


@pytest.mark.slow
@pytest.mark.integration
def test_the_spawned_processes_of_a_run_load_nothing_of_the_supervisor(tmp_path):
    """``COVTRACK_LAUNCHER=spawn``: each process is ``python -m covtrack agent ...``."""
    probed = _run_probed(tmp_path, "spawn")
    for stem, names in probed.items():
        assert "covtrack.runtime.forkclient" not in names and _hits(names) == [], stem


@pytest.mark.parametrize("verb", ["agent", "target", "router"])
def test_python_m_covtrack_verb_help_loads_nothing_of_the_supervisor(verb, tmp_path):
    folder = tmp_path / "modules"
    res = subprocess.run([*CLI, verb, "--help"], env=_probe_env(folder, "fork"),
                         capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert res.returncode == 0 and f"usage: covtrack {verb}" in res.stdout, res.stderr
    (names,) = _probed(folder).values()
    assert "covtrack.runtime.process_cli" in names and _hits(names) == []


@pytest.mark.parametrize("kind", ["agent", "target"])
def test_python_m_covtrack_robot_that_loads_its_scenario_loads_nothing_of_the_supervisor(
        kind, tmp_path):
    """The robot command as a user types it: it loads the scenario, then finds no router."""
    folder = tmp_path / "modules"
    res = subprocess.run([*CLI, kind, "--run-id", "purity", "--id", "0", "--scenario",
                          str(ROOT / "scenarios/base.toml"), "--connect", "tcp/127.0.0.1:1",
                          "--connect-timeout-ms", "300"], env=_probe_env(folder, "fork"),
                         capture_output=True, text=True, timeout=120, cwd=tmp_path)
    warning, error = res.stderr.splitlines()  # no --secret-file: its frames go unsigned
    assert res.returncode == 2 and error.startswith("covtrack: error: "), res.stderr
    assert warning.startswith(f"covtrack: warning: {kind}-0 started without --secret-file")
    (names,) = _probed(folder).values()
    assert {f"covtrack.{kind}.main", "covtrack.common.scenario.schema"} <= names
    assert _hits(names) == []


def test_python_m_covtrack_agent_in_the_loop_loads_dds_and_nothing_of_the_supervisor(tmp_path):
    """``covtrack agent --ros2-robot NAME`` with no robot there: it opens a DDS participant,
    waits ros2.odom_timeout_s for odometry, then ends in one line naming the topic."""
    pytest.importorskip("cyclonedds")
    from covtrack.runtime.ros2.config import localhost_xml

    scenario = tmp_path / "loop.toml"
    scenario.write_text((ROOT / "scenarios/base.toml").read_text()
                        + "\n[ros2]\nodom_timeout_s = 0.5\n")
    folder = tmp_path / "modules"
    env = {**_probe_env(folder, "fork"), "CYCLONEDDS_URI": localhost_xml()}
    res = subprocess.run([*CLI, "agent", "--run-id", "purity", "--id", "0", "--scenario",
                          str(scenario), "--connect", "tcp/127.0.0.1:1", "--ros2-robot",
                          "purity_tb3"], env=env, capture_output=True, text=True, timeout=120,
                         cwd=tmp_path)
    warning, error = res.stderr.splitlines()  # no --secret-file: its frames go unsigned
    assert warning.startswith("covtrack: warning: agent-0 started without --secret-file")
    assert res.returncode == 2 and error == (
        "covtrack: error: no nav_msgs/msg/Odometry on /purity_tb3/odom within 0.5 s at the "
        "start (ros2.odom_timeout_s)")
    (names,) = _probed(folder).values()
    assert {"covtrack.agent.main", "covtrack.runtime.ros2.bridge", "cyclonedds"} <= names
    assert [n for n in _hits(names) if n.split(".")[0] not in DDS] == []


def test_python_m_covtrack_router_that_routes_loads_nothing_of_the_supervisor(tmp_path):
    """The router as a user starts it: it listens, then stops on SIGTERM (bounded waits)."""
    import select
    import signal

    from covtrack.runtime.router import free_port

    folder = tmp_path / "modules"
    proc = subprocess.Popen([*CLI, "router", "--listen", f"tcp/127.0.0.1:{free_port()}"],
                            env=_probe_env(folder, "fork"), stderr=subprocess.PIPE, text=True,
                            cwd=tmp_path)
    try:
        lines: list[str] = []
        while not any("listening on tcp/127.0.0.1:" in ln for ln in lines):
            assert len(lines) < 5 and select.select([proc.stderr], [], [], 60)[0], lines
            lines.append(proc.stderr.readline())
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=30) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    (names,) = _probed(folder).values()
    assert {"covtrack.runtime.router", "zenoh"} <= names and _hits(names) == []


def test_the_process_probe_sees_the_supervisor_when_it_is_loaded(tmp_path):
    """The probe can fail: a process that did load the supervisor's CLI is seen."""
    folder = tmp_path / "modules"
    code = ("import covtrack.supervisor.cli; from covtrack.runtime.process_cli import main; "
            "main(['agent', '--help'])")
    subprocess.run([sys.executable, "-c", code], env=_probe_env(folder, "fork"),
                   capture_output=True, timeout=120, cwd=tmp_path)
    (names,) = _probed(folder).values()
    assert "covtrack.supervisor.cli" in _hits(names)


def test_the_entry_point_sends_exactly_the_process_verbs_to_the_runtime():
    from covtrack import entry
    from covtrack.runtime import process_cli

    assert entry.PROCESS_VERBS == process_cli.VERBS == tuple(process_cli.COMMANDS)
