"""`emb-hil run`: plant, ECU and VCU as separate processes over a CAN bus."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from firmware_model.errors import InputError
from hil.bus.selection import add_bus_arguments, spec_from_args
from hil.logs.writer import log_format
from hil.nodes.base import MODES
from hil.nodes.factory import add_node_arguments, options_from_args
from hil.timing.placement import add_placement_argument
from hil.run.loop import RunConfig, run_hil
from hil.run.summary import build_summary, plot, terminal_lines, write_json

NAME = "run"
HELP = "run a scenario with plant, ECU and VCU as separate processes over CAN"
DESCRIPTION = """\
Run a scenario hardware-in-the-loop style: the brake corner (plant), the ECU
(EcuTask with the fixed-point fuzzy controller, 1 ms task) and the VCU (playing the
scenario) run as three OS processes and talk only through the CAN frames of
dbc/emb.dbc. This process records every frame (--log) and writes a summary (--json).

Default bus: emb-mesh (hil/bus/mesh.py), unix sockets between the processes, no
server; this command makes a private directory for it and removes it at the end
(--channel DIR joins a given one). --bus remote: a python-can-remote server on
python-can's virtual interface, bound to 127.0.0.1 on a free port, started and
stopped by this command (--channel ws://... joins one). --bus virtual runs
the nodes as threads of this process; --bus socketcan --channel vcan0, or any
python-can interface / configuration (CAN_INTERFACE, CAN_CHANNEL, CAN_CONFIG, config
files, --can-config), puts them on that bus.

Modes: lockstep (paced by frames, deterministic, faster than real time) and
realtime (wall clock, ECU task at 1 kHz; the summary gives jitter and overruns).
Faults: --fault SPEC (repeatable; grammar in hil/faults/spec.py, docs/reliability.md)
wraps every node's bus in a seeded fault injector (drop, delay, flip, counter,
babble, stuck); the summary's "faults" section says what was injected and how the
ECU reacted (cycles to FAULT, 0 V, ECU_Status, recovery). Frame loss needs
--mode realtime (lockstep is paced by frames: a lost frame would stall it).
Exit code 1 when a node dies or the run stalls; 2 on bad input (a bad SPEC, loss
faults with lockstep); 130/143 on SIGINT/SIGTERM.
"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--mode", choices=MODES, default="lockstep")
    add_node_arguments(parser)
    add_bus_arguments(parser)
    parser.add_argument("--log", type=Path, action="append", default=[], metavar="PATH",
                        help="CAN log; format by suffix: .asc, .blf, .log (candump); "
                        "repeat for several formats")
    parser.add_argument("--json", type=Path, default=None, metavar="PATH",
                        help="write the run summary as JSON")
    parser.add_argument("--plot", type=Path, default=None, metavar="PNG",
                        help="plot clamp force and voltage over time")
    parser.add_argument("--stall-timeout", type=float, default=10.0, metavar="S",
                        help="fail when no voltage frame arrives for this long (default 10 s)")
    parser.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    add_placement_argument(parser)


def config_from_args(args: argparse.Namespace) -> RunConfig:
    for path in args.log:
        log_format(path)
    outputs = [("--json", args.json), ("--plot", args.plot), *(("--log", p) for p in args.log)]
    for flag, path in outputs:
        if path is not None and not Path(path).parent.resolve().is_dir():
            raise InputError(f"{flag} {path}: directory does not exist")
    if args.params is not None:
        from plant.params import load_params

        load_params(args.params)  # a bad file is exit 2 here, not a dead node later
    if args.tables is not None:
        from firmware_model.fuzzy_fixed import FixedFuzzyController

        FixedFuzzyController.load(args.tables)
    return RunConfig(
        options=options_from_args(args),
        mode=args.mode,
        bus=spec_from_args(args),
        log_paths=tuple(args.log),
        stall_timeout_s=args.stall_timeout,
        progress=not args.quiet,
        placement=args.placement,
    )


def run(args: argparse.Namespace) -> int:
    cfg = config_from_args(args)
    result = run_hil(cfg)
    summary = build_summary(result, cfg)
    if args.json is not None:
        write_json(summary, args.json)
    if args.plot is not None and result.monitor.voltage_count:
        # a bus the run made for itself has a throw-away channel: name the interface only
        bus_label = cfg.bus.interface if cfg.bus.needs_managed_bus else summary["bus"]
        plot(result.monitor, cfg.options, args.plot,
             f"emb-hil run {cfg.options.scenario} ({cfg.mode}, {bus_label} bus)")
    stream = sys.stdout if result.error is None else sys.stderr
    for line in terminal_lines(summary):
        print(line, file=stream)
    if result.error is not None:
        print(f"emb-hil: error: {result.error}", file=sys.stderr)
    return result.exit_code
