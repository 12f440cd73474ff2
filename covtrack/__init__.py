"""covtrack: distributed multi-robot simultaneous deployment and tracking over Eclipse Zenoh.

The installed package maps the repository's folders: ``covtrack.common`` (pure core),
``covtrack.runtime`` (Zenoh glue), ``covtrack.agent``, ``covtrack.target`` (robot processes) and
``covtrack.supervisor`` (run control, output, studies, deployment, the CLI).
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("covtrack")
except PackageNotFoundError:  # a source tree that was never installed
    __version__ = "0+unknown"

_API = ("simulate", "open_run", "sweep", "plot", "Run")


def __getattr__(name: str):
    """``covtrack.simulate``, ``open_run``, ``sweep``, ``plot`` and ``Run``, imported on first
    use: a robot process that imports ``covtrack.agent`` does not pay for the API's imports."""
    if name in _API:
        from covtrack import api

        return getattr(api, name)
    raise AttributeError(f"module 'covtrack' has no attribute {name!r}")
