"""`emb-hil bench hil`: the HIL loop over the default bus, against that bus's round trip.

In one run, for the default bus (emb-mesh) and each ``--compare`` bus (default:
python-can-remote, server on 127.0.0.1 over python-can ``virtual``), each started by
the benchmark:

1. **bare round trip** (baseline): an echo node process answers PING frames; this
   process sends the next PING after each PONG (``--pings`` round trips, after a
   warm-up), measured before and after the loop: placed by the kernel, and, where the
   loop is placed (hil.timing.placement), with its ends placed and waiting as the loop's
   corner and ECU (``split``: this thread on the corner's CPU, the echo on the ECU's,
   both busy-polling; ``pair``: both on the corner's CPU, blocking), plus once, for
   ``split``, both ends on the corner's CPU, blocking; also once with two more clients
   that receive every frame (a run has four: three nodes and the monitor);
2. **lockstep**: `emb-hil run`'s three node processes plus this process as the
   logger/monitor, ``--duration`` simulated seconds; reported as simulated s per wall
   s and wall time per cycle; ratio = lockstep cycle / the bare round trip placed and
   waiting as the loop's corner and ECU (goal <= 1.25); also the bound the nodes' own
   work sets, (round trip + work) / round trip, with the work measured in one process
   without a bus, and the loop's floor, the same loop of null nodes (the same frames,
   no work; bench._loop_floor); the goal is judged on the default bus;
3. **realtime** (default bus): first the control, a 1 kHz task with no bus whose work
   is a fixed pure-Python computation of about the ECU's CPU per tick (``--control-work``;
   bench._timer_baseline: what the machine does to a 1 ms task), then
   ``--realtime-duration`` s (default 60) of the loop on the wall clock; the ECU task's
   period jitter p50/p99/max, release latency, overruns and missed releases (goal p99
   <= 0.2 ms, 0 overruns), and how far the realtime trajectory is from the one-process
   closed loop (tolerance evidence). With ``--witness``, during both, one stall witness
   per CPU (bench._stall_witness) tells which overruns fell inside a stall of
   the machine; it perturbs what it watches (see that module), so it is off by default.
"""

# The measurements and the report are private modules beside this one (private: the
# bench registry takes only public modules as targets): bench._hil_round_trip (the bare
# round trip), bench._hil_lockstep (lockstep, the nodes' own work), bench._hil_realtime
# (realtime, the control task) and bench._hil_report (the terminal lines).

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

from bench._hil_lockstep import GOAL_RATIO, lockstep_on, node_compute_ms
from bench._hil_realtime import (
    CONTROL_WORK_S,
    GOAL_P99_MS,
    coincident,
    realtime_figures,
    timer_baseline,
)
from bench._hil_report import report_lines
from bench._hil_round_trip import bare_round_trip
from firmware_model.errors import InputError
from hil.bus.managed import MANAGED_BUSES
from hil.bus.selection import DEFAULT_INTERFACE
from hil.nodes.factory import DEFAULT_RT_PRIORITY, PERIOD_S
from hil.process.supervisor import Supervisor
from hil.timing.placement import add_placement_argument

#: importable from here as before the split (tests/bench import report_lines, node_compute_ms)
__all__ = [
    "BUS_LABELS", "CONTROL_WORK_S", "DESCRIPTION", "GOAL_P99_MS", "GOAL_RATIO", "HELP", "NAME",
    "add_arguments", "bare_round_trip", "coincident", "lockstep_on", "measure",
    "node_compute_ms", "report_lines", "run", "timer_baseline",
]

NAME = "hil"
HELP = "lockstep sim s per wall s vs the bus round trip; realtime ECU jitter and overruns"
DESCRIPTION = __doc__
BUS_LABELS = {"emb-mesh": "emb-mesh (unix sockets, no server)",
              "remote": "python-can-remote 127.0.0.1 (virtual)"}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenario", default="sine", help="scenario (default sine)")
    parser.add_argument("--duration", type=float, default=5.0, metavar="S",
                        help="lockstep simulated seconds (default 5)")
    parser.add_argument("--realtime-duration", type=float, default=60.0, metavar="S",
                        help="realtime wall seconds (default 60; 0 skips the realtime part)")
    parser.add_argument("--pings", type=int, default=2000,
                        help="bare round trips per measurement (default 2000)")
    parser.add_argument("--rt-priority", type=int, default=DEFAULT_RT_PRIORITY, metavar="N",
                        help=f"realtime SCHED_FIFO priority, 0 = normal (default "
                        f"{DEFAULT_RT_PRIORITY})")
    parser.add_argument("--compare", nargs="*", default=["remote"], choices=sorted(MANAGED_BUSES),
                        metavar="BUS", help="also measure these buses in the same run "
                        "(default: remote; the goals are judged on the default bus)")
    add_placement_argument(parser, "; the round-trip baseline is placed the same way")
    parser.add_argument("--control-work", type=float, default=CONTROL_WORK_S, metavar="S",
                        help="realtime control task: CPU time of its fixed computation per "
                        f"cycle (default {CONTROL_WORK_S}, about the ECU's work per tick; 0 = a "
                        "bare timer)")
    parser.add_argument("--witness", action="store_true",
                        help="realtime: also run a stall witness per CPU (an idle SCHED_FIFO "
                        "task above the nodes, bench/_stall_witness.py) and count the "
                        "overruns that fall inside a stall of the machine; off by default: "
                        "the witnesses' own wake-ups perturb the machine they watch (see "
                        "bench/_stall_witness.py)")
    parser.add_argument("--json", type=Path, default=None, metavar="PATH",
                        help="write the figures as JSON")


def measure(args: argparse.Namespace) -> dict:
    if args.duration <= 0 or args.pings < 10 or args.realtime_duration < 0:
        raise InputError("--duration must be > 0, --pings >= 10, --realtime-duration >= 0")
    if not 0.0 <= args.control_work < PERIOD_S:
        raise InputError(f"--control-work {args.control_work}: must be in [0, {PERIOD_S}) s")
    buses = [DEFAULT_INTERFACE, *(b for b in args.compare if b != DEFAULT_INTERFACE)]
    out: dict = {"scenario": args.scenario, "bus": BUS_LABELS.get(DEFAULT_INTERFACE, DEFAULT_INTERFACE),
                 "buses": {}}
    with tempfile.TemporaryDirectory(prefix="emb-hil-bench-") as tmp, Supervisor(Path(tmp)) as sup:
        for interface in buses:
            out["buses"][interface] = lockstep_on(interface, sup, Path(tmp), args)
    out["node_compute_ms_per_cycle"] = node_compute_ms(args.scenario)  # bus-independent
    out.update(out["buses"][DEFAULT_INTERFACE])  # the goal is judged on the default bus
    if len(buses) > 1:
        other = out["buses"][buses[1]]
        out["default_cycle_over_other_round_trip"] = {
            buses[1]: out["lockstep"]["cycle_ms"] / other["bare_round_trip"]["median_ms"]}
        hashes = {b: out["buses"][b]["lockstep"]["voltage_frames_sha256"] for b in buses}
        out["voltage_frames_identical_across_buses"] = len(set(hashes.values())) == 1
    if args.realtime_duration > 0:
        out.update(realtime_figures(args))
    return out


def run(args: argparse.Namespace) -> int:
    fig = measure(args)
    for line in report_lines(fig):
        print(line)
    if args.json is not None:
        args.json.write_text(json.dumps(fig, indent=2) + "\n")
    return 0
