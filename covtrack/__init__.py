"""covtrack: distributed multi-robot simultaneous deployment and tracking over Eclipse Zenoh.

The installed package maps the repository's folders: ``covtrack.common`` (pure core),
``covtrack.runtime`` (Zenoh glue and the processes' command line), ``covtrack.agent``,
``covtrack.target`` (robot processes) and ``covtrack.supervisor`` (run control, output,
studies, deployment, the CLI).  The Python API (``covtrack.api``, docs/api.md) is reached from
here: ``covtrack.simulate``, ``sweep``, ``compare``, ``plot``, ``open_run``, ``resume``,
``scenarios``, ``view``, ``export``, the
results ``Run``, ``Sweep`` and ``Comparison``, ``RunOptions``, and the errors ``UsageError``
(a bad argument) and ``ScenarioError`` (its base: a bad scenario file).
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("covtrack")
except PackageNotFoundError:  # a source tree that was never installed
    __version__ = "0+unknown"

_API = ("simulate", "sweep", "compare", "plot", "open_run", "resume", "scenarios", "view",
        "export", "Run", "Sweep",
        "Comparison", "RunOptions", "UsageError", "ScenarioError")


def __getattr__(name: str):
    """The API's names, imported on first use: a robot process that imports
    ``covtrack.agent`` does not pay for the API's imports."""
    if name in _API:
        from covtrack import api

        return getattr(api, name)
    raise AttributeError(f"module 'covtrack' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *_API])
