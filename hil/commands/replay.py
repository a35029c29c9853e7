"""`emb-hil replay LOG --into {ecu,plant,bus}`: re-simulate or play back a CAN log."""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Callable

from firmware_model.controllers import (DEFAULT_CONTROLLER, ECU_CONTROLLERS, check_controller,
                                        make_ecu_controller)

NAME = "replay"
MAX_SPEED = 1000.0  # playback time scale
MAX_SPIN_MS = 1000.0
MAX_START_DELAY_S = 3600.0
HELP = "replay a CAN log into a fresh ECU or plant (and compare), or onto a bus"
DESCRIPTION = """\
Replay a recorded CAN log (any format python-can reads: .asc .blf .log .trc .csv).

  --into ecu    feed the logged command and sensor frames (VCU_BrakeRequest,
                CORNER_ClampForce, CORNER_MotorState) into a fresh ECU task at their
                logged cycles and compare its ECU_VoltageCmd and ECU_Status frames
                with the logged ones, byte for byte. Exit 0 identical, 1 otherwise.
  --into plant  feed the logged ECU_VoltageCmd frames into a fresh brake corner
                (plant behind its COM layer) and compare its CORNER_ClampForce and
                CORNER_MotorState frames with the logged ones within tolerances.
  --into bus    play the log onto a python-can bus with its logged timing and report
                the timing error (p50, p99, max) against the log.

Cycle rule (--cycle-rule): 'sequence' (default) takes the node's own periodic frame
as the cycle marks (ECU: ECU_VoltageCmd; plant: CORNER_ClampForce): the inputs
logged between two marks are the inputs of the next cycle. It does not depend on
timestamps, so it is exact for lockstep logs (faster than real time) and robust to
jitter. 'time' puts a frame logged at t (s since the first frame) into cycle
round(t / 1 ms). 'aligned' (ecu only; for real-time logs) is 'sequence' where an
input logged < 2 ms before the ECU's voltage frame may have been in flight when the
task sampled the bus: the assignment that reproduces the logged outputs is searched.

Frames outside the DBC and error frames are skipped and counted. A truncated,
corrupt or empty log is an error (exit 2) naming the file and the position. Every
file and number is checked before the replay (exit 2); an output that cannot be
written is one line and exit code 1, the others are still written."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from hil.bus.selection import add_bus_arguments
    from hil.outputs import number

    parser.add_argument("log", metavar="LOG", help="the CAN log to replay")
    parser.add_argument("--into", required=True, choices=sorted(TARGETS),
                        help="what to replay the log into")
    parser.add_argument("--json", metavar="PATH", help="write the results as JSON")
    parser.add_argument("--plot", metavar="PATH",
                        help="write a plot of the replay (.png, .pdf, .svg, ...)")
    parser.add_argument("--dbc", metavar="PATH", help="DBC of the bus (default dbc/emb.dbc)")
    resim = parser.add_argument_group("ecu / plant")
    resim.add_argument("--cycle-rule", default="sequence", choices=("sequence", "time", "aligned"),
                       help="how logged frames are assigned to task cycles (see above)")
    resim.add_argument("--impl", default="python", choices=("python", "c"),
                       help="--into ecu: the ECU implementation, python (the integer model) or "
                       "c (the C99 firmware through its binding)")
    resim.add_argument("--controller", default=DEFAULT_CONTROLLER, choices=tuple(ECU_CONTROLLERS),
                       help="--into ecu: the controller the log was recorded with, as "
                       f"`emb-hil run --controller` (default: {DEFAULT_CONTROLLER})")
    resim.add_argument("--tables", metavar="PATH",
                       help="ecu: fuzzy lookup table JSON of the firmware to test "
                       "(default: the shipped table)")
    resim.add_argument("--params", metavar="PATH",
                       help="plant: parameter file (default plant/data/emb_default.toml)")
    resim.add_argument("--tolerance", action="append", default=[], metavar="SIGNAL=LSB",
                       help="plant: allowed |difference| of a signal in raw LSBs "
                       "(repeatable; overrides the documented defaults)")
    play = parser.add_argument_group("bus")
    play.add_argument("--speed", **number(0.0, MAX_SPEED, lo_open=True), default=1.0,
                      help="time scale of the playback (2 = twice as fast); default 1")
    play.add_argument("--loop", action="store_true",
                      help="repeat the log (bounded by --max-loops and --max-duration)")
    play.add_argument("--max-loops", **number(1, integer=True), default=10,
                      help="with --loop: at most this many passes (default 10)")
    play.add_argument("--max-duration", **number(0.0, lo_open=True, unit="s"), default=600.0,
                      metavar="S",
                      help="stop the playback after S seconds of schedule (default 600)")
    play.add_argument("--pacer", default="own", choices=("own", "messagesync"),
                      help="pacing loop: own (sleep then spin, default) or python-can's "
                      "MessageSync (for comparison)")
    play.add_argument("--spin-ms", **number(0.0, MAX_SPIN_MS, unit="ms"), default=2.0,
                      metavar="MS",
                      help="own pacer: spin (busy-wait) this long before each frame "
                      "instead of sleeping (default 2; less on an overloaded machine)")
    play.add_argument("--start-delay", **number(0.0, MAX_START_DELAY_S, unit="s"),
                      default=0.0, metavar="S",
                      help="wait S seconds after opening the bus before playing "
                      "(time for other tools to join a bus this command started)")
    add_bus_arguments(parser)


def _progress(label: str, unit: str = "frames"):  # noqa: ANN202 - hil.commands._progress.Progress
    from hil.commands._progress import Progress

    return Progress(label, unit=unit)


def check_inputs(args: argparse.Namespace) -> None:
    """Every file and number of the replay, before any of it (InputError)."""
    from hil.outputs import PLOT, PathCheck, check_number

    paths = PathCheck().input("LOG", args.log).input("--dbc", args.dbc)
    paths.input("--tables", args.tables).input("--params", args.params)
    paths.input("--can-config", args.can_config)
    paths.output("--json", args.json).output("--plot", args.plot, PLOT)
    paths.check()
    # values given in code (tests, other tools) get the flags' own checks
    check_number("--speed", args.speed, 0.0, MAX_SPEED, lo_open=True)
    check_number("--max-loops", args.max_loops, 1)
    check_number("--max-duration", args.max_duration, 0.0, lo_open=True, unit="s")
    check_number("--spin-ms", args.spin_ms, 0.0, MAX_SPIN_MS, unit="ms")
    check_number("--start-delay", args.start_delay, 0.0, MAX_START_DELAY_S, unit="s")
    impl = getattr(args, "impl", "python")
    controller = getattr(args, "controller", DEFAULT_CONTROLLER)
    from firmware_model.errors import InputError

    if impl != "python":
        from firmware_model.ecu_impl import check_ecu_impl

        if args.into != "ecu":
            raise InputError(f"--impl {impl}: applies to --into ecu only")
        check_ecu_impl(impl)
    if controller != DEFAULT_CONTROLLER and args.into != "ecu":
        raise InputError(f"--controller {controller}: applies to --into ecu only")
    check_controller(controller, impl)


def _run_ecu(args: argparse.Namespace) -> int:
    from hil.logs.reader import read_log
    from hil.replay.ecu import replay_into_ecu

    log = read_log(args.log)
    with _progress("replay ecu", "cycles") as bar:
        controller = make_ecu_controller(getattr(args, "controller", DEFAULT_CONTROLLER),
                                         args.tables)
        report = replay_into_ecu(log, controller=controller, dbc_path=args.dbc,
                                 cycle_rule=args.cycle_rule, progress=bar.update,
                                 impl=getattr(args, "impl", "python"))
    return _finish_resim(args, report)


def _run_plant(args: argparse.Namespace) -> int:
    from hil.logs.reader import read_log
    from hil.replay.plant import parse_tolerances, replay_into_plant

    tolerances = parse_tolerances(args.tolerance)
    log = read_log(args.log)
    with _progress("replay plant", "cycles") as bar:
        report = replay_into_plant(log, params_path=args.params, dbc_path=args.dbc,
                                   cycle_rule=args.cycle_rule, tolerances_raw=tolerances,
                                   progress=bar.update)
    return _finish_resim(args, report)


def _print(text: str) -> None:
    """Print to stdout; a closed pipe (``| head``) is not an error of the replay."""
    try:
        print(text, flush=True)
    except BrokenPipeError:
        sys.stdout = open(os.devnull, "w")  # noqa: SIM115 - the interpreter closes it


def _finish_resim(args: argparse.Namespace, report) -> int:  # type: ignore[no-untyped-def]
    from hil.outputs import OutputWriter

    _print(report.format_text())
    outputs = OutputWriter()
    outputs.text("--json", args.json, json.dumps(report.to_dict(), indent=1) + "\n")
    if args.plot:
        from hil.replay.report import plot_report

        outputs.file("--plot", args.plot, lambda tmp: plot_report(report, tmp))
    return report.exit_code or outputs.report()


def _run_bus(args: argparse.Namespace) -> int:
    import contextlib
    import time

    from hil.bus.managed import start_managed_bus
    from hil.bus.selection import close_bus, open_bus, spec_from_args
    from hil.logs.reader import read_log
    from hil.outputs import OutputWriter
    from hil.process.supervisor import Supervisor, raise_on_signals
    from hil.replay.bus import play, plot_timing

    log = read_log(args.log)
    spec = spec_from_args(args)
    loops = args.max_loops if args.loop else 1
    with raise_on_signals(), Supervisor() as supervisor, contextlib.ExitStack() as stack, \
            _progress("replay") as bar:
        if spec.needs_managed_bus:
            server = start_managed_bus(spec, supervisor)
            stack.callback(server.stop)  # also when open_bus below fails
            spec = server.spec()
            print(f"bus: {spec.describe()} (others join it with --channel)", file=sys.stderr)
        bus = open_bus(spec)
        try:
            if args.start_delay:
                time.sleep(args.start_delay)
            result = play(log.frames, bus, speed=args.speed, loops=loops,
                          max_duration_s=args.max_duration, pacer=args.pacer,
                          spin_s=args.spin_ms * 1e-3,
                          progress=bar.update)
        finally:
            close_bus(bus)
    summary = {"mode": "bus", "log": log.summary(), "bus": spec.describe(), **result.summary()}
    s = summary
    _print(
        f"played {s['frames_sent']} frames ({s['loops']} loop(s), {s['stopped_by']}) of "
        f"{log.path} onto {spec.describe()} at speed {args.speed:g} with pacer {args.pacer}: "
        f"timing error p50 {s['timing_error_p50_ms']:.3f} ms, p99 "
        f"{s['timing_error_p99_ms']:.3f} ms, max {s['timing_error_max_ms']:.3f} ms"
        + (f"; skipped {s['skipped_error_frames']} error frames" if s["skipped_error_frames"]
           else "")
    )
    outputs = OutputWriter()
    outputs.text("--json", args.json, json.dumps(summary, indent=1) + "\n")
    if args.plot:
        outputs.file("--plot", args.plot, lambda tmp: plot_timing(result, log, tmp))
    return outputs.report()


#: --into target -> handler (a registry, not an if-chain)
TARGETS: dict[str, Callable[[argparse.Namespace], int]] = {
    "ecu": _run_ecu,
    "plant": _run_plant,
    "bus": _run_bus,
}


def run(args: argparse.Namespace) -> int:
    check_inputs(args)
    return TARGETS[args.into](args)
