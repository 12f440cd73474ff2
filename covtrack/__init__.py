"""covtrack: distributed multi-robot simultaneous deployment and tracking over Eclipse Zenoh.

The installed package maps the repository's folders: ``covtrack.common`` (pure core),
``covtrack.runtime`` (Zenoh glue), ``covtrack.agent``, ``covtrack.target`` (robot processes) and
``covtrack.supervisor`` (run control, output, studies, deployment, the CLI).
"""

_API = ("simulate", "open_run", "sweep", "plot", "Run")


def __getattr__(name: str):
    """``covtrack.simulate``, ``open_run``, ``sweep``, ``plot`` and ``Run``, imported on first
    use: a robot process that imports ``covtrack.agent`` does not pay for the API's imports.
    ``__version__`` too: ``importlib.metadata`` (~10 ms) is imported inside the command's
    Ctrl-C guard (``covtrack.entry``), not before it."""
    if name == "__version__":
        from importlib.metadata import PackageNotFoundError, version

        try:
            value = version("covtrack")
        except PackageNotFoundError:  # a source tree that was never installed
            value = "0+unknown"
        globals()["__version__"] = value
        return value
    if name in _API:
        from covtrack import api

        return getattr(api, name)
    raise AttributeError(f"module 'covtrack' has no attribute {name!r}")
