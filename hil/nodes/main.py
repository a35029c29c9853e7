"""One node as its own OS process: ``python -m hil.nodes.main plant|ecu|vcu ...``.

A thin wrapper around :class:`hil.nodes.base.NodeRunner` and the node factories of
:mod:`hil.nodes.factory`:

1. build the node (plant warm-up included), open the bus (``--bus`` flags); with
   ``--fault SPEC`` the bus is wrapped in a fault injector with the role's seeded
   stream (:func:`hil.nodes.factory.wrap_node_bus`);
2. write ``--ready-file`` (if given), wait for ``--go-file`` (if given, bounded);
3. run the mode's loop until SIGTERM/SIGINT, ``--max-wall`` or, with
   ``--exit-when-finished``, the node's own end;
4. always: write ``--stats`` JSON (frame counts, node stats, timing, the injected
   faults under ``faults``), close the bus.

Exit codes: 0 stopped or finished; 1 the ``--stats`` file could not be written; 2 bad
input (every input and output is checked before the node is built); 3 bus lost; 4 no
go signal.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path

from firmware_model.errors import InputError
from hil.bus.selection import add_bus_arguments, close_bus, id_filters, open_bus, spec_from_args
from hil.outputs import PathCheck, check_number, number, write_text
from hil.timing.clock import request_fifo_priority
from hil.nodes.base import MODES, BusLost, NodeRunner
from hil.timing.placement import parse_cpus, pin_self
from hil.nodes.factory import (
    BUILTIN_NODES,
    NODE_FACTORIES,
    NodeOptions,
    add_node_arguments,
    check_fault_mode,
    options_from_args,
    wrap_node_bus,
)

EXIT_BUS_LOST = 3
EXIT_NO_GO = 4
MAX_LOCKSTEP_SPIN_S = 0.01


def add_arguments(parser: argparse.ArgumentParser, *, with_role: bool = True) -> None:
    if with_role:
        # choices is the lazy mapping itself: a built-in role is checked without reading
        # the plugins' entry points (an unknown role lists them all)
        parser.add_argument("role", choices=NODE_FACTORIES, metavar="ROLE",
                            help=f"which node to run: {', '.join(BUILTIN_NODES)} or a plugin's node")
    parser.add_argument("--mode", choices=MODES, default="lockstep")
    add_node_arguments(parser)
    add_bus_arguments(parser)
    parser.add_argument("--ready-file", type=Path, default=None, help=argparse.SUPPRESS)
    parser.add_argument("--go-file", type=Path, default=None, help=argparse.SUPPRESS)
    parser.add_argument("--stats", type=Path, default=None, metavar="PATH",
                        help="write the node's frame counts and timing as JSON on exit")
    parser.add_argument("--max-wall", **number(0.0, lo_open=True, unit="s"), default=3600.0,
                        metavar="S", help="stop after this many wall seconds (default 3600)")
    parser.add_argument("--exit-when-finished", action="store_true",
                        help="exit when the node's part of the scenario is done")
    parser.add_argument("--lockstep-spin", **number(0.0, MAX_LOCKSTEP_SPIN_S, unit="s"),
                        default=0.0, metavar="S",
                        help="lockstep: busy-poll this long for the next frame before blocking "
                        f"(s, 0..{MAX_LOCKSTEP_SPIN_S}; default 0; `emb-hil run` sets it for a "
                        "corner and an ECU on CPUs of their own, hil/timing/placement.py)")
    parser.add_argument("--cpus", default=None, metavar="LIST",
                        help="run on these CPUs only, e.g. 0 or 1,2 (default: any; "
                        "`emb-hil run` places its nodes itself, see hil/timing/placement.py)")


def _wait_go(go_file: Path, stop: threading.Event, timeout_s: float) -> float | None:
    """Wait for the go file; return the run's t0 (time.perf_counter) written in it."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and not stop.is_set():
        if go_file.exists():
            text = go_file.read_text().strip()
            if text:
                return float(text)
        time.sleep(0.001)
    return None


def run_node(role: str, options: NodeOptions, args: argparse.Namespace,
             stop: threading.Event) -> int:
    """Build, connect, run and report one node; returns the exit code. Every input is
    checked first (InputError); a ``--stats`` file that cannot be written is one line
    on stderr and exit code 1."""
    check_fault_mode(options, args.mode)  # InputError before anything starts
    check_number("--lockstep-spin", args.lockstep_spin, 0.0, MAX_LOCKSTEP_SPIN_S, unit="s")
    check_number("--max-wall", args.max_wall, 0.0, lo_open=True, unit="s")
    paths = PathCheck().input("--params", options.params_path).input("--tables", options.tables_path)
    paths.input("--can-config", getattr(args, "can_config", None))
    paths.output("--stats", args.stats)
    paths.check()
    if args.lockstep_spin and args.mode != "lockstep":
        raise InputError("--lockstep-spin applies to --mode lockstep only (realtime: --spin)")
    if args.lockstep_spin and options.rt_priority > 0:
        raise InputError("--lockstep-spin with --rt-priority: a real-time node that busy-polls "
                         "keeps the processes beside it from running; use one of them")
    cpus = parse_cpus(args.cpus) if args.cpus is not None else frozenset()
    node = NODE_FACTORIES[role](options)
    if args.mode not in getattr(node, "modes", MODES):
        raise InputError(f"node {role}: --mode {args.mode} not supported "
                         f"({', '.join(node.modes)} only)")
    spec = spec_from_args(args)
    bus = wrap_node_bus(open_bus(spec, can_filters=id_filters(node.rx_ids)), options, role,
                        getattr(node, "clock_ids", ()))
    runner = NodeRunner(
        node,
        bus,
        stop=stop,
        max_wall_s=args.max_wall,
        spin_s=getattr(node, "spin_s", 0.0) if args.mode == "realtime" else args.lockstep_spin,
        exit_when_finished=args.exit_when_finished,
    )
    code = 0
    placed = pin_self(cpus)
    scheduler = "SCHED_OTHER"
    if options.rt_priority > 0:
        scheduler = request_fifo_priority(options.rt_priority)
    try:
        if args.ready_file is not None:
            args.ready_file.write_text(str(os.getpid()))
        t0_s = None
        go = True
        if args.go_file is not None:
            t0_s = _wait_go(args.go_file, stop, 60.0)
            if t0_s is None:  # stopped while waiting, or no go within the bound
                go, code = False, 0 if stop.is_set() else EXIT_NO_GO
        if go:
            runner.run(args.mode, t0_s)
    except BusLost as err:
        print(f"emb-hil node {role}: {err}", file=sys.stderr)
        code = EXIT_BUS_LOST
    finally:
        if args.stats is not None:
            stats = {**runner.stats(), "scheduler": scheduler, "cpus": placed,
                     "lockstep_spin_s": args.lockstep_spin}
            try:
                # whole or not at all; read at once by the run, so not synced to disk
                write_text(args.stats, json.dumps(stats, indent=1), sync=False)
            except OSError as err:
                print(f"emb-hil node {role}: error: --stats {args.stats}: cannot write "
                      f"({err.strerror or err})", file=sys.stderr)
                code = code or 1
        close_bus(bus)
    return code


def main(argv: Sequence[str] | None = None) -> int:
    stop = threading.Event()

    def on_signal(_signum: int, _frame: object) -> None:
        stop.set()

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    parser = argparse.ArgumentParser(prog="python -m hil.nodes.main")
    add_arguments(parser)
    role = "?"
    try:
        args = parser.parse_args(argv)
        role = args.role
        return run_node(args.role, options_from_args(args), args, stop)
    except InputError as err:
        print(f"emb-hil node {role}: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    exit_code = main()
    sys.stdout.flush()
    sys.stderr.flush()
    # stats are written and the bus is closed: skip the interpreter teardown (numba /
    # LLVM make it slow), so that a run stops its nodes quickly
    os._exit(exit_code)
