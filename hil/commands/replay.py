"""`emb-hil replay LOG --into {ecu,plant,bus}`: re-simulate or play back a CAN log."""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path

from firmware_model.errors import InputError
from hil.bus.selection import add_bus_arguments

NAME = "replay"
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
corrupt or empty log is an error (exit 2) naming the file and the position."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("log", metavar="LOG", help="the CAN log to replay")
    parser.add_argument("--into", required=True, choices=sorted(TARGETS),
                        help="what to replay the log into")
    parser.add_argument("--json", metavar="PATH", help="write the results as JSON")
    parser.add_argument("--plot", metavar="PATH", help="write a PNG plot of the replay")
    parser.add_argument("--dbc", metavar="PATH", help="DBC of the bus (default dbc/emb.dbc)")
    resim = parser.add_argument_group("ecu / plant")
    resim.add_argument("--cycle-rule", default="sequence", choices=("sequence", "time", "aligned"),
                       help="how logged frames are assigned to task cycles (see above)")
    resim.add_argument("--tables", metavar="PATH",
                       help="ecu: fuzzy lookup table JSON of the firmware to test "
                       "(default: the shipped table)")
    resim.add_argument("--params", metavar="PATH",
                       help="plant: parameter file (default plant/data/emb_default.toml)")
    resim.add_argument("--tolerance", action="append", default=[], metavar="SIGNAL=LSB",
                       help="plant: allowed |difference| of a signal in raw LSBs "
                       "(repeatable; overrides the documented defaults)")
    play = parser.add_argument_group("bus")
    play.add_argument("--speed", type=float, default=1.0,
                      help="time scale of the playback (2 = twice as fast); default 1")
    play.add_argument("--loop", action="store_true",
                      help="repeat the log (bounded by --max-loops and --max-duration)")
    play.add_argument("--max-loops", type=int, default=10,
                      help="with --loop: at most this many passes (default 10)")
    play.add_argument("--max-duration", type=float, default=600.0, metavar="S",
                      help="stop the playback after S seconds of schedule (default 600)")
    play.add_argument("--pacer", default="own", choices=("own", "messagesync"),
                      help="pacing loop: own (sleep then spin, default) or python-can's "
                      "MessageSync (for comparison)")
    play.add_argument("--spin-ms", type=float, default=2.0, metavar="MS",
                      help="own pacer: spin (busy-wait) this long before each frame "
                      "instead of sleeping (default 2; less on an overloaded machine)")
    play.add_argument("--start-delay", type=float, default=0.0, metavar="S",
                      help="wait S seconds after opening the bus before playing "
                      "(time for other tools to join a bus this command started)")
    add_bus_arguments(parser)


def _progress_printer(
    label: str, unit: str = "frames", every_s: float = 2.0
) -> Callable[[int, int], None]:
    last = [time.monotonic()]

    def progress(done: int, total: int) -> None:
        now = time.monotonic()
        if now - last[0] >= every_s:
            last[0] = now
            print(f"{label}: {done}/{total} {unit}", file=sys.stderr, flush=True)

    return progress


def _write_json(path: str | None, doc: dict) -> None:
    if path:
        try:
            Path(path).write_text(json.dumps(doc, indent=1) + "\n")
        except OSError as err:
            raise InputError(f"--json {path}: cannot write ({err.strerror or err})") from None


def _run_ecu(args: argparse.Namespace) -> int:
    from hil.logs.reader import read_log
    from hil.replay.ecu import replay_into_ecu

    log = read_log(args.log)
    report = replay_into_ecu(log, tables_path=args.tables, dbc_path=args.dbc,
                             cycle_rule=args.cycle_rule,
                             progress=_progress_printer("replay ecu", "cycles"))
    return _finish_resim(args, report)


def _run_plant(args: argparse.Namespace) -> int:
    from hil.logs.reader import read_log
    from hil.replay.plant import parse_tolerances, replay_into_plant

    tolerances = parse_tolerances(args.tolerance)
    log = read_log(args.log)
    report = replay_into_plant(log, params_path=args.params, dbc_path=args.dbc,
                               cycle_rule=args.cycle_rule, tolerances_raw=tolerances,
                               progress=_progress_printer("replay plant", "cycles"))
    return _finish_resim(args, report)


def _print(text: str) -> None:
    """Print to stdout; a closed pipe (``| head``) is not an error of the replay."""
    try:
        print(text, flush=True)
    except BrokenPipeError:
        sys.stdout = open(os.devnull, "w")  # noqa: SIM115 - the interpreter closes it


def _finish_resim(args: argparse.Namespace, report) -> int:  # type: ignore[no-untyped-def]
    _print(report.format_text())
    _write_json(args.json, report.to_dict())
    if args.plot:
        from hil.replay.report import plot_report

        plot_report(report, args.plot)
    return report.exit_code


def _run_bus(args: argparse.Namespace) -> int:
    from hil.bus.selection import close_bus, open_bus, spec_from_args
    from hil.bus.managed import start_managed_bus
    from hil.logs.reader import read_log
    from hil.replay.bus import play, plot_timing
    from hil.process.supervisor import Supervisor, raise_on_signals

    if not args.speed > 0:
        raise InputError(f"--speed {args.speed}: must be > 0")
    if args.max_loops < 1:
        raise InputError(f"--max-loops {args.max_loops}: must be >= 1")
    if not args.max_duration > 0:
        raise InputError(f"--max-duration {args.max_duration}: must be > 0")
    if not args.spin_ms >= 0:
        raise InputError(f"--spin-ms {args.spin_ms}: must be >= 0")
    if args.start_delay < 0:
        raise InputError(f"--start-delay {args.start_delay}: must be >= 0")
    log = read_log(args.log)
    spec = spec_from_args(args)
    loops = args.max_loops if args.loop else 1
    with raise_on_signals(), Supervisor() as supervisor, contextlib.ExitStack() as stack:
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
                          progress=_progress_printer("replay"))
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
    _write_json(args.json, summary)
    if args.plot:
        plot_timing(result, log, args.plot)
    return 0


#: --into target -> handler (a registry, not an if-chain)
TARGETS: dict[str, Callable[[argparse.Namespace], int]] = {
    "ecu": _run_ecu,
    "plant": _run_plant,
    "bus": _run_bus,
}


def run(args: argparse.Namespace) -> int:
    return TARGETS[args.into](args)
