"""`emb-hil run`: plant, ECU and VCU as separate processes over a CAN bus."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from hil.run.loop import RunConfig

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
Every input and output is checked before the run starts (hil/outputs.py): outputs
distinct from each other and from the inputs, their directories writable, suffixes
known (--log: .asc .blf .log; --plot: what matplotlib writes, e.g. .png .pdf .svg).
An output that cannot be written (a full disk, an I/O error) is one line naming it and
exit code 1; the other outputs are still written, and a CAN log that failed ends at its
last complete frame.
Exit code 1 when a node dies or the run stalls, or an output failed; 2 on bad input
(a bad SPEC, loss faults with lockstep); 130/143 on SIGINT/SIGTERM.
"""

MAX_STALL_TIMEOUT_S = 3600.0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from hil.bus.selection import add_bus_arguments
    from hil.nodes.base import MODES
    from hil.nodes.factory import add_node_arguments
    from hil.outputs import number
    from hil.timing.placement import add_placement_argument

    parser.add_argument("--mode", choices=MODES, default="lockstep")
    add_node_arguments(parser, ecu_flag="--ecu")
    add_bus_arguments(parser)
    parser.add_argument("--log", type=Path, action="append", default=[], metavar="PATH",
                        help="CAN log; format by suffix: .asc, .blf, .log (candump); "
                        "repeat for several formats")
    parser.add_argument("--json", type=Path, default=None, metavar="PATH",
                        help="write the run summary as JSON")
    parser.add_argument("--plot", type=Path, default=None, metavar="PNG",
                        help="plot clamp force and voltage over time (.png, .pdf, .svg, ...)")
    parser.add_argument("--stall-timeout", **number(0, MAX_STALL_TIMEOUT_S, lo_open=True, unit="s"),
                        default=10.0, metavar="S",
                        help="fail when no voltage frame arrives for this long (default 10 s)")
    parser.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    add_placement_argument(parser)


def check_paths(args: argparse.Namespace) -> None:
    """Every file of the run, checked before anything starts (InputError)."""
    from hil.outputs import LOG, PLOT, PathCheck

    paths = PathCheck()
    paths.input("--params", args.params).input("--tables", args.tables)
    paths.input("--can-config", args.can_config)
    for path in args.log:
        paths.output("--log", path, LOG)
    paths.output("--json", args.json).output("--plot", args.plot, PLOT)
    paths.check()


def config_from_args(args: argparse.Namespace) -> RunConfig:
    """The run's configuration; every input checked and loaded first (InputError)."""
    from hil.bus.selection import spec_from_args
    from hil.nodes.factory import options_from_args
    from hil.run.loop import RunConfig

    check_paths(args)
    if args.params is not None:
        from plant.physics import load_checked_params as load_params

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


def _prepare_summary(cfg: RunConfig) -> None:
    """What the summary needs and the nodes do not: its modules, and, unless the reference
    is cached (hil.run.reference_cache), the plant's compiled code loaded (numba's cache;
    a fixed cost of a few tenths of a second per process) for the one-process closed
    loop it compares the run with. Run in a thread while the
    node processes start (they leave a CPU idle part of that time); a failure here
    shows again, and is reported, when the summary is built."""
    try:
        import hil.run.summary  # noqa: F401
        from hil.run.reference_cache import cache_dir, reference_key

        if (cache_dir() / f"{reference_key(cfg.options)}.json").is_file():
            return  # the summary reads its reference from the cache: no compiled code needed
        from plant.corner import BrakeCorner
        from plant.physics import load_checked_params as load_params

        corner = BrakeCorner(load_params(cfg.options.params_path))
        corner.advance(0.0, cfg.options.period_s)
        corner.sensors()
    except Exception:  # noqa: BLE001, S110 - see the docstring
        pass


def run(args: argparse.Namespace) -> int:
    import threading

    from hil.logs.writer import opened_logs
    from hil.outputs import OutputWriter
    from hil.run.loop import run_hil

    cfg = config_from_args(args)
    prepare = threading.Thread(target=_prepare_summary, args=(cfg,), name="prepare-summary",
                               daemon=True)
    if not cfg.bus.in_process_only:
        # node processes: this process's own imports for the run are done (hil.run.loop),
        # the thread imports only the summary's (--bus virtual builds the nodes here:
        # no concurrent imports of the same modules)
        prepare.start()
    with opened_logs() as logs:
        result = run_hil(cfg)
    if prepare.is_alive():
        prepare.join()
    from hil.run.summary import build_summary, plot, summary_json, terminal_lines

    outputs = OutputWriter()
    for log in logs:
        if log.error is not None:
            outputs.add_failure(f"--log {log.path}: {log.error}")
    summary = build_summary(result, cfg)
    outputs.text("--json", args.json, summary_json(summary))
    if args.plot is not None and result.monitor.voltage_count:
        # a bus the run made for itself has a throw-away channel: name the interface only
        bus_label = cfg.bus.interface if cfg.bus.needs_managed_bus else summary["bus"]
        title = f"emb-hil run {cfg.options.scenario} ({cfg.mode}, {bus_label} bus)"
        outputs.file("--plot", args.plot, lambda tmp: plot(result.monitor, cfg.options, tmp, title))
    stream = sys.stdout if result.error is None else sys.stderr
    for line in terminal_lines(summary):
        print(line, file=stream)
    if result.error is not None:
        print(f"emb-hil: error: {result.error}", file=sys.stderr)
    failed = outputs.report()
    return result.exit_code or failed
