"""`emb-hil bench firmware`: the C firmware against the Python ECU model, in one run.

Sections, each next to a baseline measured in the same run:

1. **host**: the receive frames of ``--host-cycles`` cycles of the one-process closed
   loop (paper-fig7, its duration replaced; the full Python ECU) are recorded, then
   stepped, each on a fresh task, best of 3, by the Python ``EcuTask.step`` (baseline),
   ``CEcuTask.step`` (the cffi wrapper) and the bare C ``ecu_step`` in a C loop over
   the frames packed beforehand; ns per cycle, the ratios python / c loop (goal >= 50x)
   and python / c wrapper, and whether the three send identical frames every cycle;
2. **random**: ``--random-cycles`` cycles of seeded random receive traffic through both
   (firmware_model.ecu_c_check.compare_random: outputs and state compared every
   cycle); mismatching cycles (goal 0) and wall s;
3. **lockstep**: `emb-hil run --scenario paper-fig7 --ecu python` and ``--ecu c``,
   interleaved, ``--runs`` times each; medians of the loop's wall s and of simulated s
   per wall s, python / c, and the voltage frames' SHA-256 (must be one for all runs);
4. **target** (not with ``--no-target``; ``skipped`` without the cross toolchain or
   QEMU): `emb-hil firmware size` and `check`: flash, RAM, worst stack against 16 KiB,
   2 KiB, 512 B, frames differing on QEMU (goal 0) and instructions per ecu_step, the
   worst as a share of the 168 000 instructions of 1 ms at 168 MHz (goal <= 5 %;
   instructions, not clock cycles);
5. **realtime** (not with ``--realtime-duration 0``; ``skipped`` without cyclictest):
   first `cyclictest -m -q -p PRIO -i 1000 -h 2000` for as many 1 ms wake-ups (the
   baseline: wake-ups >= 0.9 ms late, histogram overflows included, and its max),
   then `emb-hil run --mode realtime --ecu c` as long at the same priority: the ECU's
   overruns, jitter p99 / max, release latency max, FAULT episodes (goal: overruns <=
   cyclictest's late wake-ups).

Takes minutes with the defaults (1 000 000 random cycles: about two and a half; the
realtime part twice ``--realtime-duration``). Exit 0 when every part ran, whether the
goals are met or not (a measurement); 1 when a part failed (one line each, the others
still reported and written); 2 on bad input or without the C ECU, before any work.
"""

# The parts are private modules beside this one: bench._firmware_host (host),
# bench._firmware_parts (random, lockstep, target, realtime) and bench._firmware_report
# (the terminal lines and the markdown table).

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Callable
from pathlib import Path

NAME = "firmware"
HELP = "the C firmware vs the Python ECU: ns per cycle, bit-exactness, lockstep, M4 size, realtime"
DESCRIPTION = __doc__
MAX_REALTIME_S = 3600.0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from hil.nodes.factory import DEFAULT_RT_PRIORITY
    from hil.outputs import number

    parser.add_argument("--host-cycles", **number(1, integer=True), default=20_000,
                        metavar="N", help="closed-loop cycles recorded and timed (default 20000)")
    parser.add_argument("--random-cycles", **number(0, integer=True),
                        default=1_000_000, metavar="N",
                        help="cycles of random traffic through both ECUs (default 1000000; 0 skips)")
    parser.add_argument("--seed", **number(0, integer=True), default=0, metavar="N",
                        help="seed of the random traffic (default 0)")
    parser.add_argument("--runs", **number(1, 100, integer=True), default=3, metavar="N",
                        help="lockstep runs of each implementation (default 3)")
    parser.add_argument("--realtime-duration", **number(0.0, MAX_REALTIME_S, unit="s"),
                        default=60.0, metavar="S",
                        help="cyclictest and then the realtime run, S s each (default 60; 0 "
                        "skips; else at least 1)")
    parser.add_argument("--rt-priority", **number(0, 99, integer=True),
                        default=DEFAULT_RT_PRIORITY, metavar="N",
                        help=f"SCHED_FIFO priority of cyclictest and the realtime nodes "
                        f"(default {DEFAULT_RT_PRIORITY})")
    parser.add_argument("--no-target", action="store_true",
                        help="skip the Cortex-M4 part (cross build, QEMU)")
    parser.add_argument("--json", type=Path, metavar="PATH", help="write every figure as JSON")
    parser.add_argument("--markdown", type=Path, metavar="PATH",
                        help="write the figures as a markdown table")


def _check(args: argparse.Namespace) -> None:
    """What is refused before any work beyond the flags' own checks and the outputs'
    (bench._command): InputError, one line, exit 2."""
    from firmware_model.ecu_c import c_ecu_unavailable
    from firmware_model.errors import InputError

    if 0 < args.realtime_duration < 1:
        raise InputError(f"--realtime-duration {args.realtime_duration!r}: must be 0 (skip) "
                         "or at least 1 s")
    reason = c_ecu_unavailable()
    if reason is not None:
        raise InputError(reason)


def _argv(args: argparse.Namespace) -> list[str]:
    """The options of this run, as typed (the outputs left out)."""
    out = ["bench", "firmware", "--host-cycles", str(args.host_cycles), "--random-cycles",
           str(args.random_cycles), "--seed", str(args.seed), "--runs", str(args.runs),
           "--realtime-duration", f"{args.realtime_duration:g}", "--rt-priority",
           str(args.rt_priority)]
    return out + (["--no-target"] if args.no_target else [])


def measure(args: argparse.Namespace, log: Callable[[str], None]) -> tuple[dict, list[str]]:
    """Every section's figures and the lines of the parts that failed."""
    from bench._all_run import machine_facts
    from bench._firmware_host import host_figures
    from bench._firmware_parts import (
        PartFailed,
        lockstep_figures,
        random_figures,
        realtime_figures,
        target_figures,
    )

    fig: dict = {"argv": _argv(args), "machine": machine_facts()}
    load_before = os.getloadavg()[0]
    parts = {
        "host": lambda: host_figures(args.host_cycles, log),
        "random": (lambda: random_figures(args.random_cycles, args.seed, log))
        if args.random_cycles else None,
        "lockstep": lambda: lockstep_figures(args.runs, log),
        "target": (lambda: target_figures(log)) if not args.no_target else None,
        "realtime": (lambda: realtime_figures(args.realtime_duration, args.rt_priority, log))
        if args.realtime_duration else None,
    }
    skipped = {"random": "--random-cycles 0", "target": "--no-target",
               "realtime": "--realtime-duration 0"}
    failed: list[str] = []
    for name, part in parts.items():
        if part is None:
            fig[name] = {"skipped": skipped[name]}
            continue
        try:
            fig[name] = part()
        except (PartFailed, RuntimeError) as err:
            fig[name] = {"error": str(err)}
            failed.append(f"emb-hil bench firmware: the {name} part failed: {err}")
    fig["loadavg_1min"] = [load_before, os.getloadavg()[0]]
    fig["failed_parts"] = [n for n in parts if "error" in fig[n]]
    return fig, failed


def run(args: argparse.Namespace) -> int:
    from bench._firmware_report import markdown_table, report_lines
    from hil.outputs import OutputWriter

    _check(args)
    fig, failed = measure(args, lambda s: print(s, file=sys.stderr, flush=True))
    for line in report_lines(fig):
        print(line)
    outputs = OutputWriter()
    outputs.text("--json", args.json, json.dumps(fig, indent=1) + "\n")
    outputs.text("--markdown", args.markdown, markdown_table(fig))
    for line in failed:
        print(line, file=sys.stderr)
    return outputs.report() or (1 if failed else 0)
