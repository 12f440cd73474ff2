"""The ``covtrack`` command line: subcommands and their commands (argument groups: ``cli_args``).

``cli_args.DESCRIPTION`` and ``EPILOG`` are what ``covtrack --help`` shows."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from covtrack import __version__
from covtrack.common.defaults import LOCAL_ENDPOINT
from covtrack.common.scenario.schema import ScenarioError, load
from covtrack.runtime import process_cli
from covtrack.runtime.lowlatency import LowLatencyUnavailable
from covtrack.supervisor import cli_access, shipped
from covtrack.supervisor.cli_args import (
    DESCRIPTION,
    EPILOG,
    add_compare,
    add_processes,
    add_run,
    fault_overrides,
    flag_keys,
    lease_override,
    use_formatter,
)
from covtrack.supervisor.cli_hints import CliParser, blame_flag
from covtrack.supervisor.deploy import compose
from covtrack.supervisor.output import figures_cli
from covtrack.supervisor.output.report import report_end, report_interrupted
from covtrack.supervisor.ros2 import cli as ros2_cli
from covtrack.supervisor.study import sweep_cli


def build_parser() -> argparse.ArgumentParser:
    parser = CliParser(prog="covtrack", description=DESCRIPTION, epilog=EPILOG)
    parser.add_argument("--version", action="version", version=f"covtrack {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="SUBCOMMAND",
                                parser_class=CliParser)
    add_run(sub)
    shipped.add_parser(sub)
    add_compare(sub)
    sweep_cli.add_parser(sub)
    figures_cli.add_parser(sub)
    add_processes(sub)
    compose.add_parser(sub)
    cli_access.add_flags(sub)
    ros2_cli.add_export(sub)
    use_formatter(parser)
    return parser


def cmd_run(args) -> int:
    from covtrack.api import execute
    from covtrack.supervisor import preflight
    from covtrack.supervisor.output.rundir import new_run_id

    preflight.run_flags(args)  # everything is checked before anything is written or started
    sc = load_flagged(args, [*fault_overrides(args), *ros2_cli.overrides(args)])
    ros2_cli.check_run(args.ros2, args.ros2_range, sc, centralized=args.centralized)
    run_id = args.run_id if args.run_id is not None else new_run_id(sc.run.name)
    preflight.run_id(run_id, "--run-id" if args.run_id is not None else
                     "run.name (the run id is made of it; or give --run-id)")
    out = Path(args.out) / run_id
    preflight.out_dir(Path(args.out), out)
    if not args.centralized:
        preflight.processes(sc, local_router=not args.connect)
        low_latency_line(args.low_latency)
    _warn_reduced(sc)
    mode = "centralized" if args.centralized else "distributed"
    if mode == "distributed":
        from covtrack.runtime.lifetime import sigterm_as_interrupt

        sigterm_as_interrupt()  # stop like Ctrl-C: the children shut down cleanly
    summary = execute(sc, out, run_options(args), mode=mode, run_id=run_id)
    return report_end(summary, out)


def run_options(args):
    """The ``RunOptions`` that ``covtrack run``'s flags say (``supervisor.run.options``)."""
    from covtrack.supervisor.run.distributed import Timeouts
    from covtrack.supervisor.run.options import RunOptions

    return RunOptions(rerun=args.rerun, rerun_url=args.rerun_connect,
                      progress=not args.no_progress,
                      connect=args.connect[0] if args.connect else None,
                      timeouts=Timeouts(step_s=args.step_timeout),
                      connect_timeout_ms=args.connect_timeout_ms,
                      zenoh_config_file=args.zenoh_config, low_latency=args.low_latency,
                      open_run=args.open, secret_file=args.secret_file, ros2=args.ros2)


def load_flagged(args, flag_items: list[str]):
    """The scenario of ``args`` with its ``--set`` items, then the items its flags stand for;
    an error about a key a flag set names the flag (``cli_hints.blame_flag``)."""
    try:
        return load(shipped.resolve(args.scenario), [*args.overrides, *flag_items])
    except ScenarioError as exc:
        raise blame_flag(exc, flag_keys(args)) from None


def low_latency_line(mode) -> None:
    """With ``--low-latency``: check the request can be held (LowLatencyUnavailable, before
    anything starts, if not) and say in one line that it will be."""
    from covtrack.runtime.lowlatency import DEVICE, unavailable_reason

    if mode is True:
        reason = unavailable_reason()
        if reason is not None:
            raise LowLatencyUnavailable(reason)
        print(f"covtrack: low latency: holding a PM QoS request ({DEVICE} = 0: idle CPUs poll "
              "instead of sleeping, machine-wide) while the run lasts", file=sys.stderr)


def _warn_reduced(sc) -> None:
    from covtrack.common.control.tracking import effective_sensing_radius

    s, reduced = effective_sensing_radius(sc.agents.sensing_radius_m, sc.agents.comm_radius_m)
    if reduced:
        print(f"covtrack: warning: r = {sc.agents.comm_radius_m} m < 2s: the sensing radius is "
              f"reduced from {sc.agents.sensing_radius_m} m to r/2 = {s} m (paper, Sec. 3.3)",
              file=sys.stderr)


def cmd_view(args) -> int:
    from covtrack.supervisor.output.viewer import view

    return view(Path(args.run_dir))


def cmd_resume(args) -> int:
    from covtrack.runtime.lifetime import sigterm_as_interrupt
    from covtrack.supervisor.preflight import plots, viewer
    from covtrack.supervisor.run.resume import resume

    sigterm_as_interrupt()  # stop like Ctrl-C, as `covtrack run`: the children shut down
    plots()  # before steps.jsonl is cut back to its complete records
    if args.rerun == "connect":
        viewer(None)  # a viewer at Rerun's default address, or nothing starts
    low_latency_line(args.low_latency)
    summary = resume(Path(args.run_dir), rerun=args.rerun, progress=not args.no_progress,
                     low_latency=args.low_latency)
    return report_end(summary, Path(args.run_dir))


def cmd_supervisor(args) -> int:
    from covtrack.runtime.lifetime import sigterm_as_interrupt
    from covtrack.runtime.lowlatency import cpu_latency_request
    from covtrack.supervisor import preflight

    sigterm_as_interrupt()  # docker stop ends it as Ctrl-C: robots told, summary, recording
    preflight.supervisor_flags(args)  # before the run directory or the session
    sc = load_flagged(args, [*lease_override(args), *ros2_cli.overrides(args)])
    ros2_cli.check_run(args.ros2, args.ros2_range, sc)
    low_latency_line(args.low_latency)
    with cpu_latency_request(args.low_latency) as held:
        return _supervisor(args, sc, held)


def _supervisor(args, sc, low_latency: bool) -> int:
    """The supervisor alone: the run directory, the barrier; every end in summary.json."""
    from covtrack.common.control.lloyd import Params
    from covtrack.common.protocol.topics import check_run_id
    from covtrack.supervisor.output.recorder import Recorder, run_outcome
    from covtrack.supervisor.run.launch import fault_summary, session_config, supervise
    from covtrack.supervisor.run.options import RunOptions
    from covtrack.supervisor.run.rejoin import rejoin_hooks, rejoin_timeouts

    connect = (args.connect or [LOCAL_ENDPOINT])[0]
    check_run_id(args.run_id)  # bad input is refused before anything is written
    session_config(sc, connect, args.connect_timeout_ms, args.zenoh_config)
    cred = cli_access.process_credentials(args, ("supervisor", 0))
    params = Params.from_scenario(sc)
    out = Path(args.out) / args.run_id
    rec = Recorder(out, sc, params, "distributed", rerun=args.rerun)
    events = None
    with run_outcome() as end:
        opts = RunOptions(rerun=args.rerun, progress=not args.no_progress, connect=connect,
                          timeouts=rejoin_timeouts(sc, args.process_timeout),
                          connect_timeout_ms=args.connect_timeout_ms,
                          zenoh_config_file=args.zenoh_config, low_latency=low_latency,
                          ros2=args.ros2)
        if opts.ros2:  # before the robots are told the run is on
            from covtrack.supervisor.ros2.mirror import attach

            attach(rec, sc)
        _startup, error, events = supervise(sc, params, rec, args.run_id, connect, opts,
                                             hooks=rejoin_hooks(args.process_timeout),
                                             credentials=cred)
        if error is not None:
            end.abort(error)
    summary = rec.finish(end.outcome, {"run_id": args.run_id, "low_latency": low_latency,
                                       "access": "open" if cred is None else "closed",
                                       "faults": fault_summary(sc, events)},
                         error=end.error)
    return report_end(summary, out)


def cmd_compare(args) -> int:
    from covtrack.supervisor.output.compare import compare_runs, parameter_differences

    params = parameter_differences(Path(args.run_a), Path(args.run_b))
    if params:
        print(f"parameters differ ({len(params)}; information only, the result below compares "
              "the step records):")
        for line in params[:20]:
            print(f"  {line}")
        if len(params) > 20:
            print(f"  ... {len(params) - 20} more")
    diffs = compare_runs(Path(args.run_a), Path(args.run_b), args.tol)
    for d in diffs[:50]:
        print(d)
    if len(diffs) > 50:
        print(f"... {len(diffs) - 50} more differences")
    print("equal" if not diffs else f"{len(diffs)} differences")
    return 0 if not diffs else 1


COMMANDS = {"run": cmd_run, "scenarios": shipped.cmd_scenarios, "compare": cmd_compare,
            **process_cli.COMMANDS, "supervisor": cmd_supervisor, "resume": cmd_resume,
            "view": cmd_view, "compose": compose.cmd_compose,
            "sweep": sweep_cli.cmd_sweep, "plot": figures_cli.cmd_plot,
            "export": ros2_cli.cmd_export}


def main(argv: list[str] | None = None) -> int:
    from covtrack.supervisor.output.report import stdout_gone
    from covtrack.supervisor.output.rundir import RunWriteError

    args = build_parser().parse_args(argv)
    try:
        return COMMANDS[args.command](args)
    except KeyboardInterrupt as exc:  # RunInterrupted: the run's summary.json is written
        return report_interrupted(exc)
    except RunWriteError as exc:  # e.g. the disk full, and summary.json not written either
        print(f"covtrack: error: {exc}", file=sys.stderr)
        return 1
    except ScenarioError as exc:
        print(f"covtrack: error: {exc}", file=sys.stderr)
        return 2
    except FileNotFoundError as exc:
        print(f"covtrack: error: {exc.filename}: no such file", file=sys.stderr)
        return 2
    except (ConnectionError, ValueError, LowLatencyUnavailable) as exc:
        if isinstance(exc, BrokenPipeError) and stdout_gone():  # `covtrack compare A B | head`
            return 141  # as a shell reports a command ended by SIGPIPE, and no error line
        print(f"covtrack: error: {exc}", file=sys.stderr)
        return 2



if __name__ == "__main__":
    sys.exit(main())
