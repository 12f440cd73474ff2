"""``covtrack view RUN_DIR``: open a run's recording in the Rerun viewer, or say how to."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from collections.abc import Mapping
from pathlib import Path


def _rerun_command() -> list[str]:
    exe = Path(sys.executable).with_name("rerun")
    if exe.is_file():
        return [str(exe)]
    found = shutil.which("rerun")
    return [found] if found else [sys.executable, "-m", "rerun"]


def view(run_dir: str | Path, *, env: Mapping[str, str] | None = None) -> int:
    """Open RUN_DIR/recording.rrd in the Rerun viewer; 0 if launched, non-zero otherwise."""
    rrd = Path(run_dir) / "recording.rrd"
    if not rrd.is_file():
        print(f"covtrack: no Rerun recording at {rrd}", file=sys.stderr)
        return 2
    env = os.environ if env is None else env
    if not (env.get("DISPLAY") or env.get("WAYLAND_DISPLAY")):
        print(
            "covtrack: no display here (DISPLAY and WAYLAND_DISPLAY are unset).\n"
            f"Copy {rrd} to a machine with a display and open it with:\n"
            f"    rerun {rrd.name}\n"
            "(`pip install rerun-sdk==0.41.0` provides `rerun`), or serve it to a browser from\n"
            f"here with `rerun --serve-web {rrd}` and forward ports 9090 (web) and 9876 (gRPC).",
            file=sys.stderr,
        )
        return 1
    subprocess.Popen([*_rerun_command(), str(rrd)], start_new_session=True)
    return 0


DEFAULT_VIEWER_URL = "rerun+http://127.0.0.1:9876/proxy"  # Rerun's own default for connect


def viewer_unreachable(url: str | None, timeout_s: float = 1.0) -> str | None:
    """Why ``--rerun connect`` could not reach a viewer at ``url`` (None: Rerun's default),
    in a few words; None if something accepts connections there.

    Checked before a run starts (``supervisor.preflight``): without a viewer the run would go
    on and then hang in the recording's last flush, so it is refused instead (exit 2).
    """
    from urllib.parse import urlsplit

    url = url or DEFAULT_VIEWER_URL
    parts = urlsplit(url.removeprefix("rerun+"))
    try:
        host, port = parts.hostname, parts.port or 9876
    except ValueError as exc:
        return f"not a viewer URL ({exc})"
    if parts.scheme not in ("http", "https") or not host:
        return "not a viewer URL such as " + DEFAULT_VIEWER_URL
    import socket

    try:
        with socket.create_connection((host, port), timeout=timeout_s):
            return None
    except OSError as exc:
        return exc.strerror or type(exc).__name__
