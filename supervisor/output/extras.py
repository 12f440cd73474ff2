"""The optional outputs of a run: the Rerun recording (rerun-sdk) and the plots (matplotlib).

A robot host may have neither (``pip install covtrack`` without the ``supervisor`` extra): a run
then says so in one line and goes on without them.  Asking for a recording by name without
rerun-sdk is an error (``RecordingUnavailable``).  ``COVTRACK_PLOTS=off`` draws no plots at the
end of a run (``covtrack plot RUN_DIR`` draws them later): for scripts and tests that make many
runs whose figures nobody looks at (~3 s of matplotlib per run at base).
"""

from __future__ import annotations

import os
import sys

EXTRA = "covtrack[supervisor]"


class RecordingUnavailable(ValueError):
    """A Rerun recording was asked for by name, and rerun-sdk is not installed."""


def outputs(rerun: str | None):
    """(the sink class or None, the plot writer or None, the missing distributions).

    Imports rerun-sdk (unless ``rerun="off"``) and matplotlib here, before anything is written.
    The one line about what is missing is printed here too.
    """
    missing, sink_class, plotter = [], None, None
    if rerun != "off":
        try:
            sink_class = import_sink()
        except ModuleNotFoundError as exc:
            if not _is_missing(exc, "rerun"):
                raise
            if rerun is not None:
                raise RecordingUnavailable(
                    f"--rerun {rerun} needs rerun-sdk, which is not installed: "
                    f"pip install '{EXTRA}', or --rerun off") from None
            missing.append("rerun-sdk")
    try:
        if plots_wanted():
            from covtrack.supervisor.output.plots import write_plots as plotter
    except ModuleNotFoundError as exc:
        if not _is_missing(exc, "matplotlib"):
            raise
        missing.append("matplotlib")
    if missing:
        print(f"covtrack: {missing_line(missing)}", file=sys.stderr)
    return sink_class, plotter, missing


def import_sink():
    """``rerun_sink.RerunSink``, imported with Rerun's own log lines off: rerun-sdk sets up its
    Rust logger when it is imported, from ``RUST_LOG``, so that variable is ``off`` meanwhile
    (unless the user set it), then removed (the run's children do not inherit it).  A write
    error of the recording (a full disk) is then told in covtrack's one line only."""
    before = os.environ.get("RUST_LOG")
    if before is None:
        os.environ["RUST_LOG"] = "off"
    try:
        from covtrack.supervisor.output.rerun_sink import RerunSink
    finally:
        if before is None:
            os.environ.pop("RUST_LOG", None)
    return RerunSink


def plots_wanted() -> bool:
    """False if ``COVTRACK_PLOTS=off``: no plots at the end of a run (``covtrack plot`` draws
    them later), e.g. for many runs whose figures nobody looks at; ``on`` or unset: plots."""
    value = os.environ.get("COVTRACK_PLOTS", "on")
    if value not in ("on", "off"):
        raise ValueError(f"COVTRACK_PLOTS={value!r}: expected on or off")
    return value == "on"


def _is_missing(exc: ModuleNotFoundError, package: str) -> bool:
    return exc.name is not None and (exc.name == package or exc.name.startswith(package + "."))


def missing_line(missing: list[str]) -> str:
    what = {"rerun-sdk": "no Rerun recording", "matplotlib": "no plots"}
    return (f"{' and '.join(missing)} not installed: {', '.join(what[m] for m in missing)} "
            f"(pip install '{EXTRA}')")
