"""`emb-hil faults loop|e2e|load|report|campaign`: inject faults, measure what the brake does."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # the command's help imports no numeric library
    from hil.reliability.campaign import CampaignResult

NAME = "faults"
HELP = "fault injection: measured detection/reaction cycles and E2E detection statistics"
DESCRIPTION = (
    "Inject bus faults into the closed loop (real EcuTask, CornerCom and plant, frames\n"
    "through python-can virtual buses wrapped by hil.faults.injector.FaultInjectingBus, simulated\n"
    "time) and measure the cycles from injection to detection, safe state and report.\n\n"
    "  loop   --fault SPEC        one fault, one line of the reliability table\n"
    "  e2e                        exhaustive 1/2/3-bit and random corruption of every frame\n"
    "  load                       emb-hil run on a bus flooded by a bounded babbler\n"
    "  report                     every experiment of docs/reliability.md plus e2e\n"
    "  campaign                   seeded random fault plans, every run checked against the\n"
    "                             safety invariants of hil/reliability/invariants.py\n\n"
    "Every file and number is checked before any experiment runs (exit 2); an output\n"
    "that cannot be written is one line and exit code 1, the others are still written.\n"
)
MIN_CYCLES, MAX_CYCLES = 10, 600_000
MIN_TRIALS = 1000
MAX_LOAD_FACTOR = 10.0
MAX_LOAD_DURATION_S = 60.0
MAX_PLANS = 100_000
MAX_CAMPAIGN_CYCLES = 10_000
#: plans x cycles of one campaign: about an hour on one core at ~0.2 ms per cycle
MAX_CAMPAIGN_TOTAL_CYCLES = 20_000_000
MAX_CAMPAIGN_WORKERS = 64
SHOWN_VIOLATIONS = 10


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from hil.bus.selection import DEFAULT_INTERFACE, MANAGED_INTERFACES
    from hil.faults.spec import __doc__ as spec_doc
    from hil.outputs import number

    sub = parser.add_subparsers(dest="verb", metavar="{loop,e2e,load,report,campaign}")
    sub.required = True
    loop = sub.add_parser(
        "loop", help="run one fault in the closed loop and print its reaction",
        description=spec_doc, formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    loop.add_argument("--fault", action="append", required=True, metavar="SPEC",
                      help="fault SPEC (repeatable; grammar above)")
    loop.add_argument("--cycles", **number(MIN_CYCLES, MAX_CYCLES, integer=True),
                      default=None, help="1 ms cycles to run (default: the report's, 700)")
    loop.add_argument("--json", type=Path, default=None, metavar="PATH", help="write the reaction as JSON")
    loop.add_argument("--plot", type=Path, default=None, metavar="PNG",
                      help="plot force, voltage, states (.png, .pdf, .svg, ...)")
    loop.set_defaults(handler=_loop)
    e2e = sub.add_parser("e2e", help="E2E detection: exhaustive bit errors and random corruption")
    _e2e_args(e2e)
    e2e.set_defaults(handler=_e2e)
    load = sub.add_parser("load", help="emb-hil run on a bus flooded by a bounded babbler process")
    load.add_argument("--mode", choices=("lockstep", "realtime"), default="lockstep")
    load.add_argument("--load-factor", **number(0.0, MAX_LOAD_FACTOR), default=5.0,
                      help="flood = this many times the contract's worst-case load (default 5)")
    load.add_argument("--duration", **number(0.0, MAX_LOAD_DURATION_S, lo_open=True, unit="s"),
                      default=3.0, metavar="S", help="scenario seconds (default 3)")
    load.add_argument("--json", type=Path, default=None, metavar="PATH", help="the run's summary JSON")
    load.add_argument("--bus", choices=MANAGED_INTERFACES, default=DEFAULT_INTERFACE,
                      help=f"the bus this command starts for the run and the flood (default "
                      f"{DEFAULT_INTERFACE})")
    load.set_defaults(handler=_load)
    report = sub.add_parser("report", help="every experiment and the E2E statistics")
    _e2e_args(report)
    report.add_argument("--markdown", type=Path, default=None, metavar="PATH", help="write the tables")
    report.set_defaults(handler=_report)
    campaign = sub.add_parser(
        "campaign", help="seeded random fault plans in the closed loop, every run checked against "
        "the safety invariants",
        description="Draw --plans random fault plans (plan i of --seed S is always the same SPEC), "
        "run each in the loop of `emb-hil faults loop` for --cycles cycles on --workers processes "
        "and check every run against the safety invariants (docs/reliability.md, section Safety "
        "invariants under random faults). Prints the violations per invariant and the first "
        "ones with the command that reproduces each. Exit 1 if any invariant is broken (with "
        "--allow-known: only if one is broken that no named known hole explains).")
    campaign.add_argument("--plans", **number(1, MAX_PLANS, integer=True), default=500,
                          help="random fault plans to run (default 500)")
    campaign.add_argument("--seed", **number(0, 2**63 - 1, integer=True), default=1,
                          help="campaign seed (default 1)")
    campaign.add_argument("--cycles", **number(MIN_CYCLES, MAX_CAMPAIGN_CYCLES, integer=True),
                          default=None, help="1 ms cycles per run (default 700, as `faults loop`)")
    campaign.add_argument("--workers", **number(1, MAX_CAMPAIGN_WORKERS, integer=True), default=None,
                          help="worker processes (default and at most: the CPUs; 1: in this process)")
    campaign.add_argument("--json", type=Path, default=None, metavar="PATH",
                          help="write the summary and the first violations as JSON")
    campaign.add_argument("--allow-known", action="store_true",
                          help="exit 0 when every violation is one of the named known holes")
    campaign.set_defaults(handler=_campaign)


def _e2e_args(parser: argparse.ArgumentParser) -> None:
    from hil.outputs import number

    parser.add_argument("--trials", **number(MIN_TRIALS, integer=True), default=1_000_000,
                        help=f"random corruptions per frame (default 1e6, at least {MIN_TRIALS})")
    parser.add_argument("--seed", type=int, default=2026, help="seed of the random corruptions (frame i uses seed + i)")
    parser.add_argument("--max-weight", type=int, default=3, choices=(1, 2, 3),
                        help="exhaustive bit errors up to this many bits (default 3)")
    parser.add_argument("--json", type=Path, default=None, metavar="PATH", help="write results as JSON")


def run(args: argparse.Namespace) -> int:  # pragma: no cover - the verbs' handlers run
    raise AssertionError("unreachable")


def _check(args: argparse.Namespace, *outputs: tuple[str, Path | None, bool]) -> None:
    """The verb's outputs ((flag, path, is a plot)) and numbers, before any work."""
    from hil.outputs import PLOT, PathCheck, check_number

    paths = PathCheck()
    for flag, path, is_plot in outputs:
        paths.output(flag, path, PLOT if is_plot else None)
    paths.check()
    if getattr(args, "trials", None) is not None:
        check_number("--trials", args.trials, MIN_TRIALS)


def _loop(args: argparse.Namespace) -> int:
    from hil.faults.spec import parse_fault_spec
    from hil.outputs import OutputWriter, check_number
    from hil.reliability.report import RUN_CYCLES, run_experiment

    if args.cycles is None:
        args.cycles = RUN_CYCLES
    check_number("--cycles", args.cycles, MIN_CYCLES, MAX_CYCLES)
    _check(args, ("--json", args.json, False), ("--plot", args.plot, True))
    spec = "; ".join(args.fault)
    parse_fault_spec(spec)  # InputError (one line) before the loop runs
    reaction, trace, nominal = run_experiment(spec, args.cycles)
    row = reaction.row()
    row["voltage_identical_to_fault_free"] = bool((trace.ecu_voltage_raw == nominal.ecu_voltage_raw).all())
    row["fault_stats"] = trace.fault_stats
    for key in ("detect_cycles", "reaction_cycles", "reported_cycles", "degraded_cycles", "recovered_cycles"):
        print(f"{key:18s} {row[key] if row[key] is not None else '-'}")
    print(f"frames affected    {row['frames_affected']}")
    print(f"invalid-frame cycles {row['e2e_errors']}")
    print(f"max |dF| vs fault-free {row['max_force_dev_n']:.0f} N; final ECU state {row['final_state']}")
    print(f"ECU believed a force > 500 N off the sent one in {row['belief_error_cycles']} cycles "
          f"(max {row['max_belief_error_n']:.0f} N)")
    print(f"corner drove while the ECU commanded DriveEnable 0 in {row['unwanted_drive_cycles']} cycles; "
          f"the ECU commanded drive the corner did not apply in {row['lost_drive_cycles']} cycles")
    outputs = OutputWriter()
    outputs.text("--json", args.json, json.dumps(row, indent=1, default=str) + "\n")
    if args.plot is not None:
        from hil.plots.faults import plot_fault_run

        outputs.file("--plot", args.plot, lambda tmp: plot_fault_run(reaction, trace, nominal, tmp))
    return outputs.report()


def _load(args: argparse.Namespace) -> int:
    """Start a bus of our own (``--bus``), a babbler client and `emb-hil run` on it."""
    import contextlib
    import subprocess
    import tempfile

    from hil.bus.selection import BusSpec, close_bus, id_filters, open_bus
    from hil.bus.managed import start_managed_bus
    from hil.bus.load import bus_load
    from hil.faults.babbler import Babbler, frames_per_ms_for_load
    from firmware_model.com_contract import load_contract
    from hil.outputs import check_number
    from hil.process.supervisor import Supervisor

    check_number("--load-factor", args.load_factor, 0.0, MAX_LOAD_FACTOR)
    check_number("--duration", args.duration, 0.0, MAX_LOAD_DURATION_S, lo_open=True, unit="s")
    _check(args, ("--json", args.json, False))
    per_ms = frames_per_ms_for_load(args.load_factor * bus_load(load_contract()).total_worst)
    with tempfile.TemporaryDirectory(prefix="emb-hil-load-") as tmp, Supervisor(Path(tmp)) as sup, \
            contextlib.ExitStack() as stack:
        out = Path(tmp) / "run.json" if args.json is None else args.json
        server = start_managed_bus(BusSpec(interface=args.bus), sup)
        stack.callback(server.stop)  # also when the flood bus cannot open
        if args.mode == "realtime" and server.child is not None:
            # as `emb-hil run` does for the server it owns: the relay above the nodes (50)
            from hil.timing.clock import request_fifo_priority

            request_fifo_priority(60, server.child.pid)
        flood_bus = open_bus(server.spec(), can_filters=id_filters([0x7FF]))
        babbler = Babbler(flood_bus, per_ms=max(per_ms, 1e-3), max_s=args.duration * 20 + 60,
                          max_frames=10_000_000 if per_ms > 0 else 1, seed=1)
        if per_ms > 0:
            babbler.start()
        try:
            run = subprocess.run(
                [sys.executable, "-m", "hil.cli", "run", "--mode", args.mode, "--scenario", "paper-fig7",
                 "--duration", repr(args.duration), *server.spec().to_argv(), "--json", str(out), "--quiet"],
                capture_output=True, text=True, timeout=args.duration * 60 + 120,
            )
        finally:
            babbler.stop()
            if babbler.is_alive():
                babbler.join(5)
            close_bus(flood_bus)
        print(f"flood: {babbler.sent} frames of 0x7F0 ({per_ms:.2f} per ms = {args.load_factor:g} x "
              f"the worst-case load), {babbler.errors} send errors")
        print(run.stdout, end="")
        print(run.stderr, end="", file=sys.stderr)
    return run.returncode


def e2e_results(args: argparse.Namespace) -> dict[str, list[dict]]:
    from firmware_model.com_contract import CONTRACT_FRAMES, load_contract
    from hil.outputs import check_number
    from hil.reliability.e2e_coverage import (
        contract_bit_errors,
        e2e_config,
        random_corruption,
        realistic_frames,
    )

    check_number("--trials", args.trials, MIN_TRIALS)
    contract = load_contract()
    exhaustive = []
    for weight in range(1, args.max_weight + 1):
        for r in contract_bit_errors(weight):
            exhaustive.append({**r.__dict__, "missed_examples": list(r.missed_examples)})
            print(f"{r.frame:18s} {weight}-bit: {r.trials:7d} corruptions, {r.missed} accepted", file=sys.stderr)
    randoms = []
    for i, name in enumerate(CONTRACT_FRAMES):
        t0 = time.perf_counter()
        r = random_corruption(name, e2e_config(contract, name), realistic_frames(contract, name),
                              args.trials, args.seed + i)  # independent samples per frame
        randoms.append({**r.__dict__, "rate": r.rate, "z": r.z, "wall_s": time.perf_counter() - t0})
        print(f"{name:18s} random: {r.accepted}/{r.trials} accepted (predicted {r.predicted_rate * r.trials:.0f}, "
              f"z {r.z:+.2f}); CRC alone passed {r.accepted_crc_only}", file=sys.stderr)
    return {"exhaustive": exhaustive, "random": randoms}


def _e2e(args: argparse.Namespace) -> int:
    from hil.outputs import OutputWriter

    _check(args, ("--json", args.json, False))
    results = e2e_results(args)
    outputs = OutputWriter()
    outputs.text("--json", args.json, json.dumps(results, indent=1) + "\n")
    missed = any(r["missed"] for r in results["exhaustive"])
    return outputs.report() or (1 if missed else 0)


def e2e_markdown(results: dict[str, list[dict]]) -> str:
    lines = ["| frame | DLC | 1-bit accepted | 2-bit accepted | 3-bit accepted |", "|---|---|---|---|---|"]
    by_frame: dict[str, dict[int, dict]] = {}
    for r in results["exhaustive"]:
        by_frame.setdefault(r["frame"], {})[r["weight"]] = r
    for name, weights in by_frame.items():
        cells = [f"{weights[w]['missed']} of {weights[w]['trials']}" if w in weights else "-" for w in (1, 2, 3)]
        lines.append(f"| {name} | {weights[1]['length_bytes']} | " + " | ".join(cells) + " |")
    lines += ["", "| frame | trials | CRC passed | accepted (E2E) | predicted | z |", "|---|---|---|---|---|---|"]
    for r in results["random"]:
        lines.append(
            f"| {r['frame']} | {r['trials']} | {r['accepted_crc_only']} ({r['accepted_crc_only'] / r['trials'] * 256:.3f}/256) "
            f"| {r['accepted']} ({r['rate']:.3e}) | {r['predicted_rate'] * r['trials']:.1f} ({r['predicted_rate']:.3e}) "
            f"| {r['z']:+.2f} |"
        )
    return "\n".join(lines)


def _report(args: argparse.Namespace) -> int:
    from hil.commands._progress import Progress
    from hil.outputs import OutputWriter
    from hil.reliability.report import markdown_table, run_all

    _check(args, ("--json", args.json, False), ("--markdown", args.markdown, False))
    with Progress("emb-hil faults report", unit="experiments") as bar:
        rows = run_all(progress=lambda i, n, name: bar.update(i, n, note=name))
    table = markdown_table(rows)
    print(table)
    results = e2e_results(args)
    e2e_table = e2e_markdown(results)
    print(e2e_table)
    outputs = OutputWriter()
    outputs.text("--markdown", args.markdown, table + "\n\n" + e2e_table + "\n")
    if args.json is not None:
        doc = {"reactions": [{**r.row(), "expect": e.expect, "voltage_identical": same} for e, r, same in rows],
               **results}
        outputs.text("--json", args.json, json.dumps(doc, indent=1, default=str) + "\n")
    return outputs.report()


def _campaign(args: argparse.Namespace) -> int:
    import os

    from firmware_model.errors import InputError
    from hil.commands._progress import Progress
    from hil.outputs import OutputWriter, check_number
    from hil.reliability.report import RUN_CYCLES

    if args.cycles is None:
        args.cycles = RUN_CYCLES
    if args.workers is None:
        args.workers = min(os.cpu_count() or 1, MAX_CAMPAIGN_WORKERS)
    check_number("--cycles", args.cycles, MIN_CYCLES, MAX_CAMPAIGN_CYCLES)
    if args.plans * args.cycles > MAX_CAMPAIGN_TOTAL_CYCLES:
        raise InputError(f"--plans {args.plans} x --cycles {args.cycles}: at most "
                         f"{MAX_CAMPAIGN_TOTAL_CYCLES:,} cycles per campaign")
    _check(args, ("--json", args.json, False))
    from hil.reliability.campaign import run_campaign

    with Progress("emb-hil faults campaign", total=args.plans, unit="plans") as bar:
        result = run_campaign(args.plans, args.seed, args.cycles, args.workers,
                              progress=lambda done, total, bad: bar.update(done, total, note=f"{bad} violations"))
    _print_campaign(result)
    outputs = OutputWriter()
    outputs.text("--json", args.json, json.dumps(result.to_json(), indent=1) + "\n")
    failed = result.unknown_violations if args.allow_known else result.total_violations
    return outputs.report() or (1 if failed else 0)


def _print_campaign(result: CampaignResult) -> None:
    """The summary of a campaign on stdout: counts, the first violations, their commands."""
    print(f"campaign seed {result.seed}: {result.runs} runs of {result.cycles} cycles on "
          f"{result.workers} worker(s) in {result.wall_s:.1f} s wall ({result.runs / max(result.wall_s, 1e-9):.1f} plans/s)")
    print(f"{'invariant':40s} {'violations':>10s}  (known holes)")
    for name, count in result.violations_by_invariant.items():
        holes = ", ".join(f"{hole} {n}" for hole, n in result.known_by_invariant[name].items())
        print(f"{name:40s} {count:10d}  {holes}")
    for title, counts in (("known holes", result.known_by_hole), ("excluded by rule", result.excluded_by_rule)):
        hit = ", ".join(f"{name} {n}" for name, n in counts.items() if n)
        print(f"{title}: {hit or 'none'}")
    print(f"violations: {result.total_violations}, of them explained by no known hole: "
          f"{result.unknown_violations}")
    spread = ", ".join(f"{k} {v:.0f}" for k, v in result.overshoot_percentiles_n.items())
    print(f"clamp force over the request, largest per run (N): {spread}; the largest: plan "
          f"{result.max_overshoot_spec!r}")
    shown = sorted(result.violations, key=lambda v: (v.known_hole is not None, v.plan_index))[:SHOWN_VIOLATIONS]
    if shown:
        print(f"first violations ({len(shown)} of {result.total_violations}; unexplained first):")
    for v in shown:
        label = f"known hole {v.known_hole}" if v.known_hole else "NOT EXPLAINED"
        print(f"  {v.invariant} [{label}] plan {v.plan_index}, from cycle {v.first_cycle}, "
              f"{v.n_cycles} cycle(s): {v.text}")
        print(f"    {v.command}")
