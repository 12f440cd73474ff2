"""The arguments of the Python API (``covtrack.api``) checked as ``covtrack``'s flags are:
``UsageError`` (a ``ValueError``) naming the parameter, as the CLI's line names the flag."""

from __future__ import annotations

import difflib
import json
from collections.abc import Mapping

from covtrack.common.scenario.schema import ScenarioError
from covtrack.supervisor.preflight import UsageError
from covtrack.supervisor.run.options import FAULT_FLAGS

MODES = ("centralized", "distributed")
RERUN_MODES = (None, "file", "spawn", "serve", "connect", "off")
# keyword argument -> [faults] key: the fault flags of `covtrack run` (--fault-seed: fault_seed)
FAULT_PARAMS = {**{flag[2:].replace("-", "_"): key for flag, key, *_ in FAULT_FLAGS},
                "kill": "kill"}


def fault_items(faults: Mapping[str, object] | None,
                 flags: Mapping[str, object]) -> list[tuple[str, str]]:
    """``(parameter, --set item)`` of ``faults={"loss": 0.2}`` and of ``loss=0.2``."""
    items = [("faults", f"faults.{k}={json.dumps(v)}") for k, v in (faults or {}).items()]
    for name, value in flags.items():
        if name not in FAULT_PARAMS:
            close = difflib.get_close_matches(name, [*FAULT_PARAMS, "faults"], n=1)
            hint = f"; did you mean {close[0]}?" if close else ""
            raise UsageError(f"{name}: not a parameter of simulate{hint}")
        if value is not None:
            value = list(value) if name == "kill" and not isinstance(value, str) else value
            value = [value] if name == "kill" and isinstance(value, str) else value
            items.append((name, f"faults.{FAULT_PARAMS[name]}={json.dumps(value)}"))
    return items


def override_items(overrides) -> list[tuple[str, str]]:
    """``{"run.steps": 20}`` / ``["run.steps=20"]`` as ``(parameter, --set item)``."""
    if overrides is None:
        return []
    if isinstance(overrides, Mapping):
        return [("overrides", f"{k}={json.dumps(v)}") for k, v in overrides.items()]
    if isinstance(overrides, str):
        raise UsageError(f"overrides: a mapping or a list of KEY=VALUE, got the string "
                         f"{overrides!r}")
    items = list(overrides)
    for item in items:
        if not isinstance(item, str) or "=" not in item:
            raise UsageError(f"overrides: expected KEY=VALUE, got {item!r}")
    return [("overrides", item) for item in items]


def blamed(exc: ScenarioError, items: list[tuple[str, str]]) -> Exception:
    """The scenario's error, as a UsageError of the parameter whose item it names."""
    text = str(exc)
    for param, item in reversed(items):
        key = item.split("=", 1)[0].strip()
        if any(f"{key}{end}" in text for end in (":", "[", " ")):
            return UsageError(f"{param}: {text}")
    return exc


def choice(param: str, value, allowed: tuple) -> None:
    if value not in allowed:
        shown = ", ".join(repr(a) for a in allowed)
        raise UsageError(f"{param}: expected one of {shown}, got {value!r}")


def as_param(fn, *args, **kwargs) -> None:
    """A preflight check, its flag's name (``--step-timeout``) said as the parameter's."""
    try:
        fn(*args, **kwargs)
    except UsageError as exc:
        text = str(exc)
        if text.startswith("--"):
            flag, rest = text.split(":", 1)
            text = flag[2:].replace("-", "_") + ":" + rest
        raise UsageError(text) from None


def check_run_args(a: dict) -> None:
    """The checks of ``covtrack run``'s flags, on ``simulate``'s keyword arguments."""
    from covtrack.supervisor import preflight

    choice("mode", a["mode"], MODES)
    choice("rerun", a["rerun"], RERUN_MODES)
    choice("low_latency", a["low_latency"], (True, False, "auto"))
    choice("ros2", a["ros2"], (True, False))
    choice("ros2_range", a["ros2_range"], (None, "localhost", "subnet"))
    if a["rerun_connect"] is not None and a["rerun"] != "connect":
        raise UsageError(f"rerun_connect: needs rerun='connect', got rerun={a['rerun']!r}")
    as_param(preflight.run_id, a["run_id"], "run_id")
    as_param(preflight.lease, a["lease_ms"])
    as_param(preflight.timeout, "step_timeout", a["step_timeout"])
    as_param(preflight.timeout, "connect_timeout_ms", a["connect_timeout_ms"], 1e-3)
    as_param(preflight.readable_file, "zenoh_config", a["zenoh_config"])
    as_param(preflight.launcher)
    as_param(preflight.plots)
    if a["rerun"] == "connect":
        as_param(preflight.viewer, a["rerun_connect"])
    if a["out"] is None and a["mode"] == "distributed":
        raise UsageError("out: None keeps a run in memory, which only a centralised run can (a "
                         "distributed run's processes log to its run directory, and "
                         "`covtrack resume` needs it); give a folder")


def check_ros2(sc, *, ros2: bool, ros2_range: str | None, mode: str) -> None:
    """``covtrack run``'s ROS 2 checks (``supervisor.ros2.cli.check_run``) on ``simulate``'s
    arguments: the ``ros2`` extra, no robots in the loop centralised, ``ros2_range`` only with
    ROS 2; the error of a flag names the parameter."""
    from covtrack.runtime.ros2 import Ros2Unavailable
    from covtrack.supervisor.ros2.cli import check_run

    try:
        as_param(check_run, ros2, ros2_range, sc, centralized=mode == "centralized")
    except Ros2Unavailable as exc:
        text = str(exc)
        raise UsageError(text[2:] if text.startswith("--") else text) from None
