"""covtrack: distributed multi-robot simultaneous deployment and tracking over Eclipse Zenoh.

The installed package maps the repository's folders: ``covtrack.common`` (pure core),
``covtrack.runtime`` (Zenoh glue and the processes' command line), ``covtrack.agent``,
``covtrack.target`` (robot processes) and ``covtrack.supervisor`` (run control, output,
studies, deployment, the CLI).  The Python API (``covtrack.api``, docs/api.md) is reached from
here: ``covtrack.simulate``, ``sweep``, ``compare``, ``plot``, ``open_run``, ``resume``,
``scenarios``, ``view``, ``export``, the
results ``Run``, ``Sweep`` and ``Comparison``, ``RunOptions``, the errors ``UsageError``
(a bad argument) and ``ScenarioError`` (its base: a bad scenario file), and the figure
functions of ``covtrack.figures`` (``covtrack.metrics_figure(run)`` returns a ``Figure``).
"""

_API = ("simulate", "sweep", "compare", "plot", "open_run", "resume", "scenarios", "view",
        "export", "Run", "Sweep",
        "Comparison", "RunOptions", "UsageError", "ScenarioError")


def __getattr__(name: str):
    """The API's names and the figure functions (``covtrack.figures``), imported on first use:
    a robot process that imports ``covtrack.agent`` does not pay for the API's imports.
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
    import covtrack.figures as figures  # stdlib only until a figure is drawn

    if name == "figures" or name in figures.__all__:
        return figures if name == "figures" else getattr(figures, name)
    raise AttributeError(f"module 'covtrack' has no attribute {name!r}")


def __dir__() -> list[str]:
    import covtrack.figures as figures

    return sorted({*globals(), *_API, *figures.__all__, "figures"})
