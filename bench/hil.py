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

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from firmware_model.errors import InputError
from bench._loop_floor import loop_floor
from bench._stall_witness import (
    DEFAULT_PERIOD_S,
    DEFAULT_THRESHOLD_S,
    account,
    stall_summary,
    stall_text,
    witnessed,
)
from hil.bus.selection import BUS_GONE_ERRORS, DEFAULT_INTERFACE, BusSpec, close_bus, open_bus
from bench._cycle_anatomy import cycle_anatomy
from hil.bus.managed import MANAGED_BUSES, start_managed_bus
from bench.nodes.echo import measure_round_trips
from hil.nodes.factory import DEFAULT_RT_PRIORITY, PERIOD_S, NodeOptions
from hil.run.hosts import ProcessNodes
from hil.nodes.vcu import REQUEST_EVERY
from hil.timing.placement import (
    add_placement_argument,
    available_cpus,
    cpus_argv,
    lockstep_spin,
    pinned,
    plan_for,
)
from hil.run.loop import RunConfig, run_hil
from hil.run.summary import build_summary, cause_text, work_text
from hil.process.supervisor import Supervisor

NAME = "hil"
HELP = "lockstep sim s per wall s vs the bus round trip; realtime ECU jitter and overruns"
DESCRIPTION = __doc__
GOAL_RATIO = 1.25
GOAL_P99_MS = 0.2
WITNESS_EXTRA_S = 8.0  # the run's start (processes, warm-up) and end around the schedule
WITNESS_PERIOD_MS = DEFAULT_PERIOD_S * 1e3
WITNESS_THRESHOLD_MS = DEFAULT_THRESHOLD_S * 1e3
#: the control task's fixed work per cycle (s): about the ECU's median CPU per realtime tick
CONTROL_WORK_S = 7.5e-5  # the ECU: p50 0.074 ms (emb-hil run --mode realtime, sine, 10 s)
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
                        "the witnesses' own wake-ups make the machine stall more often (measured)")
    parser.add_argument("--json", type=Path, default=None, metavar="PATH",
                        help="write the figures as JSON")


def _rtt_stats(rtts: list[float]) -> dict[str, float]:
    s = sorted(rtts)
    return {
        "count": len(s),
        "median_ms": statistics.median(s) * 1e3,
        "mean_ms": statistics.fmean(s) * 1e3,
        "p99_ms": s[min(len(s) - 1, int(0.99 * len(s)))] * 1e3,
        "max_ms": s[-1] * 1e3,
    }


def _mean_median(before: dict, after: dict) -> float:
    """The mean of the round-trip medians before and after the loop (ms)."""
    return statistics.fmean([before["median_ms"], after["median_ms"]])


def _drain(bus, stop: threading.Event) -> None:  # noqa: ANN001
    while not stop.is_set():
        try:
            bus.recv(0.05)
        except BUS_GONE_ERRORS:
            return


def bare_round_trip(spec: BusSpec, supervisor: Supervisor, workdir: Path, pings: int,
                    listeners: int = 0, cpus: frozenset[int] | None = None,
                    echo_cpus: frozenset[int] | None = None, spin_s: float = 0.0) -> dict:
    """Round trips between this process and an echo node process over ``spec``;
    ``listeners`` extra clients (threads here) receive every frame meanwhile, as the
    monitor, VCU and the other node do during a run; ``cpus``: this thread runs there,
    ``echo_cpus`` (default: ``cpus``) the echo process; ``spin_s``: both ends busy-poll
    that long for each frame before blocking (as a lockstep run places its corner and
    ECU and lets them wait)."""
    echo_cpus = echo_cpus or cpus
    sub = Path(tempfile.mkdtemp(prefix="echo-", dir=workdir))  # fresh ready/go files
    echo = ProcessNodes(supervisor, spec, "lockstep", NodeOptions(), sub, roles=("echo",),
                        placement={"echo": echo_cpus} if echo_cpus else None,
                        spin_s={"echo": spin_s})
    echo.start()
    bus = None
    stop = threading.Event()
    extra = [open_bus(spec) for _ in range(listeners)]
    threads = [threading.Thread(target=_drain, args=(b, stop), daemon=True) for b in extra]
    for t in threads:
        t.start()
    try:
        echo.wait_ready()
        bus = open_bus(spec, can_filters=[{"can_id": 0x7E8, "can_mask": 0x7FF, "extended": False}])
        echo.go(time.perf_counter())
        with pinned(cpus):
            measure_round_trips(bus, min(200, pings), spin_s=spin_s)  # warm-up
            rtts = measure_round_trips(bus, pings, spin_s=spin_s)
    finally:
        stop.set()
        for t in threads:
            t.join(1.0)
        for b in extra:
            close_bus(b)
        close_bus(bus)
        echo_stats = echo.stop().get("echo", {})
    if len(rtts) < pings:
        raise RuntimeError(f"bare round trip: only {len(rtts)} of {pings} PONGs came back")
    return {**_rtt_stats(rtts), "clients": 2 + listeners,
            "cpus": cpus_argv(cpus) if cpus else "any",
            "echo_cpus": echo_stats.get("cpus"), "spin_s": spin_s,
            "echo_spin_s": echo_stats.get("lockstep_spin_s")}  # the echo's own stats


def node_compute_ms(scenario: str, cycles: int = 2000) -> dict[str, float]:
    """Wall time per lockstep cycle of the three nodes' own work, in this process, no
    bus: ECU (COM, E2E, state machine, fuzzy), corner (plant step, sensors, COM), VCU,
    each with the python-can message conversion its runner does (ms per cycle)."""
    from hil.nodes.base import to_frame, to_message
    from hil.nodes.factory import NODE_FACTORIES

    opts = NodeOptions(scenario, duration_s_override=cycles * 1e-3)
    corner, ecu, vcu = (NODE_FACTORIES[r](opts) for r in ("plant", "ecu", "vcu"))
    spent = {"ecu": 0.0, "plant": 0.0, "vcu": 0.0}
    sensors = corner.start()
    pending = sensors + vcu.start()
    for frame in sensors:  # the VCU counts the corner's cycles by its MotorState frames
        if frame.arbitration_id in vcu.rx_ids:
            vcu.on_frame(to_frame(to_message(frame)))
    clock = time.perf_counter
    for _ in range(cycles):
        t0 = clock()
        out = []
        for frame in pending:
            out += ecu.on_frame(to_frame(to_message(frame)))
        t1 = clock()
        sensors = []
        for frame in out:
            if frame.arbitration_id in corner.rx_ids:
                sensors += corner.on_frame(to_frame(to_message(frame)))
        t2 = clock()
        pending = list(sensors)
        for frame in sensors + out:
            if frame.arbitration_id in vcu.rx_ids:
                pending += vcu.on_frame(to_frame(to_message(frame)))
        t3 = clock()
        spent["ecu"] += t1 - t0
        spent["plant"] += t2 - t1
        spent["vcu"] += t3 - t2
    if ecu.cycle != cycles:  # a loop that stopped early would time nothing
        raise RuntimeError(f"node work: the ECU ran {ecu.cycle} of {cycles} cycles")
    per = {k: v / cycles * 1e3 for k, v in spent.items()}
    return {**per, "total": sum(per.values()), "ecu_cycles": ecu.cycle}


def lockstep_on(interface: str, sup: Supervisor, workdir: Path, args: argparse.Namespace) -> dict:
    """Bare round trip (before, after, with 2 more listeners; where the loop is placed
    also with its ends placed and waiting as the loop's corner and ECU, and both on the
    corner's CPU, blocking) and the lockstep loop on a fresh ``interface`` bus owned by
    this run (hil.bus.managed). The goal's baseline is the round trip placed and
    waiting as the loop's corner and ECU are (like for like)."""
    plan = plan_for(args.placement, "lockstep", relayed=BusSpec(interface=interface).relayed)
    alike = {"cpus": plan.get("plant"), "echo_cpus": plan.get("ecu"),
             "spin_s": lockstep_spin(plan).get("plant", 0.0)}
    manager = start_managed_bus(BusSpec(interface=interface), sup)
    try:
        spec = manager.spec()
        print(f"bench hil [{interface}]: bare round trip ...", file=sys.stderr, flush=True)
        before = bare_round_trip(spec, sup, workdir, args.pings)
        alike_before = bare_round_trip(spec, sup, workdir, args.pings, **alike) if plan else None
        print(f"bench hil [{interface}]: lockstep ...", file=sys.stderr, flush=True)
        options = NodeOptions(args.scenario, duration_s_override=args.duration)
        cfg = RunConfig(options=options, mode="lockstep", bus=spec, progress=True,
                        progress_every_s=5.0, placement=args.placement)
        result = run_hil(cfg)
        if result.error:
            raise RuntimeError(f"lockstep run on {interface} failed: {result.error}")
        summary = build_summary(result, cfg, reference=False)
        print(f"bench hil [{interface}]: the loop's floor (null nodes) ...", file=sys.stderr,
              flush=True)
        floor = loop_floor(spec, sup, workdir, options, plan)
        after = bare_round_trip(spec, sup, workdir, args.pings)
        alike_after = bare_round_trip(spec, sup, workdir, args.pings, **alike) if plan else None
        one_cpu = bare_round_trip(spec, sup, workdir, args.pings, cpus=plan.get("plant")) \
            if alike["spin_s"] else None  # the loop busy-polls: also the blocking one
        loaded = bare_round_trip(spec, sup, workdir, args.pings, listeners=2)
    finally:
        manager.stop()
    cycles = summary["cycles_completed"]
    cycle_ms = result.loop_wall_s / cycles * 1e3
    free_ms = _mean_median(before, after)
    rtt = {"before": before, "after": after, "free_median_ms": free_ms, "with_2_listeners": loaded}
    if alike_before and alike_after:
        rtt["placed_alike"] = {"before": alike_before, "after": alike_after,
                               "median_ms": _mean_median(alike_before, alike_after)}
    if one_cpu:
        rtt["one_cpu_blocking"] = one_cpu
    # like for like: the baseline's ends are placed and wait as the loop's corner and ECU
    rtt["median_ms"] = rtt["placed_alike"]["median_ms"] if "placed_alike" in rtt else free_ms
    return {
        "bare_round_trip": rtt,
        "lockstep": {
            "cycles": cycles,
            "loop_wall_s": result.loop_wall_s,
            "sim_s_per_wall_s": summary["sim_s_per_wall_s"],
            "cycle_ms": cycle_ms,
            "placement": result.placement or {},
            # how long each node busy-polled for its frames (its own stats)
            "spin_s": {r: result.node_stats.get(r, {}).get("lockstep_spin_s")
                       for r in ("plant", "ecu", "vcu")},
            "cycle_over_round_trip": cycle_ms / rtt["median_ms"],
            "cycle_over_free_round_trip": cycle_ms / free_ms,
            "cycle_over_round_trip_4_clients": cycle_ms / loaded["median_ms"],
            "goal_ratio": GOAL_RATIO,
            "goal_met": cycle_ms / rtt["median_ms"] <= GOAL_RATIO,
            "voltage_frames_sha256": summary["voltage_frames_sha256"],
            # cycle by cycle, from the voltage frames' stamps (bench._cycle_anatomy)
            "anatomy": _over_round_trip(
                cycle_anatomy(result.monitor.trajectory.voltage_stamp_s), rtt["median_ms"]),
            # null nodes: the same frames, placement and waiting, no work (_loop_floor)
            "floor": {**floor, "over_round_trip": floor["cycle_ms"] / rtt["median_ms"],
                      "cycle_over_floor": cycle_ms / floor["cycle_ms"],
                      "anatomy": _over_round_trip(floor["anatomy"], rtt["median_ms"])},
        },
    }


def _over_round_trip(anatomy: dict | None, round_trip_ms: float) -> dict | None:
    """``anatomy`` (bench._cycle_anatomy) with its plain cycle over the round trip."""
    if anatomy is None:
        return None
    return {**anatomy, "plain_over_round_trip": anatomy["plain_median_ms"] / round_trip_ms}


def _anatomy_line(label: str, ls: dict) -> list[str]:
    """The cycle-by-cycle line of the lockstep loop and of its floor (none without them)."""
    real, floor = ls.get("anatomy"), ls.get("floor", {}).get("anatomy")
    if not real or not floor:
        return []
    return [
        f"[{label}] cycle by cycle (the voltage frames' stamps, medians): a plain cycle "
        f"{real['plain_median_ms']:.3f} ms = {real['plain_over_round_trip']:.2f} x the round "
        f"trip (the floor's {floor['plain_median_ms']:.3f} ms = "
        f"{floor['plain_over_round_trip']:.2f} x); each {REQUEST_EVERY}th cycle waits for the "
        f"VCU's request, {real['request_median_ms']:.3f} ms (floor "
        f"{floor['request_median_ms']:.3f}), "
        f"and the one after {real['after_request_median_ms']:.3f} ms (floor "
        f"{floor['after_request_median_ms']:.3f}): the VCU adds {real['vcu_share_ms']:.3f} ms "
        f"to the average cycle (floor {floor['vcu_share_ms']:.3f})"]


def coincident(a_s: list[float], b_s: list[float], window_s: float) -> int:
    """How many of the times ``a_s`` have one of ``b_s`` within ``window_s``."""
    return sum(1 for a in a_s if any(abs(a - b) <= window_s for b in b_s))


def timer_baseline(args: argparse.Namespace) -> dict:
    """The control 1 kHz task (bench._timer_baseline) in a child process, with
    the realtime nodes' waiter, priority and spin and ``--control-work`` s of fixed work
    per cycle, for ``--realtime-duration`` s."""
    cycles = int(round(args.realtime_duration * 1e3))
    done = subprocess.run(
        [sys.executable, "-m", "bench._timer_baseline", "--cycles", str(cycles),
         "--rt-priority", str(args.rt_priority), "--spin", repr(NodeOptions().spin_s),
         "--work-s", repr(args.control_work)],
        capture_output=True, text=True, timeout=args.realtime_duration * 3 + 60)
    if done.returncode != 0:
        raise RuntimeError(f"timer baseline failed: {done.stderr.strip()[-300:]}")
    return json.loads(done.stdout)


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
        print(f"bench hil: control 1 kHz task, no bus, {args.realtime_duration:.0f} s (the "
              f"machine's own jitter) ...", file=sys.stderr, flush=True)
        cpus = available_cpus()
        with witnessed(args.witness, args.realtime_duration + 5.0, args.rt_priority, cpus) as w:
            baseline = timer_baseline(args)
            reports = w.collect() if w else []
        # the control: the machine's stalls with no HIL running
        baseline["machine_stalls"] = stall_summary(reports)
        baseline["witness_error"] = w.error if w else None
        baseline["overruns_in_machine_stalls"] = account(baseline, reports, 1e-3)
        out["realtime_timer_baseline"] = baseline
        print(f"bench hil: realtime {args.realtime_duration:.0f} s ...", file=sys.stderr, flush=True)
        options = NodeOptions(args.scenario, duration_s_override=args.realtime_duration,
                              rt_priority=args.rt_priority)
        cfg = RunConfig(options=options, mode="realtime", progress=True, progress_every_s=10.0)
        with witnessed(args.witness, args.realtime_duration + WITNESS_EXTRA_S, args.rt_priority,
                       cpus) as w:
            result = run_hil(cfg)
            reports = w.collect() if w else []
        summary = build_summary(result, cfg, reference=True)
        ecu = summary["timing"].get("ecu", {})
        metrics = summary["metrics"]
        out["realtime"] = {
            "duration_s": args.realtime_duration,
            "ok": result.error is None,
            "error": result.error,
            "scheduler": summary["nodes"].get("ecu", {}).get("scheduler"),
            "ecu": ecu,
            "plant": summary["timing"].get("plant", {}),
            "goal_p99_ms": GOAL_P99_MS,
            "goal_met": bool(ecu) and ecu["jitter_p99_ms"] <= GOAL_P99_MS and ecu["overruns"] == 0,
            "ecu_state_history": summary["ecu_state_history"][:20],
            "vs_closed_loop": {k: metrics.get(k) for k in (
                "voltage_frames_differing", "first_differing_cycle", "max_abs_voltage_diff_v",
                "max_abs_force_diff_n", "delta_bus_minus_closed_loop", "within_tolerance",
                "tolerance_violations")},
            "fault_episodes": sum(1 for s in summary["ecu_state_history"] if s["state"] == "FAULT"),
            "machine_stalls": stall_summary(reports),
            "witness_error": w.error if w else None,
            "ecu_overruns_in_machine_stalls": account(ecu, reports, options.period_s),
            "plant_overruns_in_machine_stalls": account(
                summary["timing"].get("plant", {}), reports, options.period_s),
            "ecu_overruns_with_a_corner_overrun_within_5_ms": coincident(
                ecu.get("overrun_releases_s", []),
                summary["timing"].get("plant", {}).get("overrun_releases_s", []), 5e-3),
        }
    return out


def _bus_lines(label: str, fig: dict, c: dict[str, float]) -> list[str]:
    """``c``: the nodes' own work per cycle (node_compute_ms), the same on every bus."""
    rt, ls = fig["bare_round_trip"], fig["lockstep"]
    lines = [
        f"[{label}] bare round trip (2 processes, placed by the kernel): median "
        f"{rt['before']['median_ms']:.3f} / {rt['after']['median_ms']:.3f} ms (before/after), "
        f"p99 {rt['before']['p99_ms']:.3f} ms; with 2 more listening clients (4, as in a "
        f"run): median {rt['with_2_listeners']['median_ms']:.3f} ms",
    ]
    if "placed_alike" in rt:
        same = rt["placed_alike"]
        first = same["before"]
        waits = (f"busy-polling {first['spin_s'] * 1e3:.1f} ms, then blocking"
                 if first["spin_s"] else "blocking")
        lines.append(
            f"[{label}] bare round trip, ends on CPU {first['cpus']} / {first['echo_cpus']}, "
            f"{waits}, as the loop's corner and ECU: median {same['before']['median_ms']:.3f} / "
            f"{same['after']['median_ms']:.3f} ms (before/after): the goal's baseline")
    if "one_cpu_blocking" in rt:
        one = rt["one_cpu_blocking"]
        lines.append(f"[{label}] bare round trip, both ends on CPU {one['cpus']}, blocking (the "
                     f"'pair' placement's baseline): median {one['median_ms']:.3f} ms")
    bound = (rt["median_ms"] + c["total"]) / rt["median_ms"]
    placed = ", ".join(f"{r} {cpus}" for r, cpus in ls["placement"].items()) or "by the kernel"
    lines += [
        f"[{label}] lockstep (CPUs: {placed}): {ls['cycles']} cycles in "
        f"{ls['loop_wall_s']:.2f} s = {ls['sim_s_per_wall_s']:.2f} sim s / wall s, "
        f"{ls['cycle_ms']:.3f} ms per cycle = {ls['cycle_over_round_trip']:.2f} x its bare "
        f"round trip (goal <= {GOAL_RATIO}: {'met' if ls['goal_met'] else 'missed'}); "
        f"{ls['cycle_over_free_round_trip']:.2f} x the kernel-placed one, "
        f"{ls['cycle_over_round_trip_4_clients']:.2f} x the 4-client one",
        f"[{label}] the loop's floor: null nodes (bench.nodes.null: the same frames, placement "
        f"and waiting, no work) {ls['floor']['cycle_ms']:.3f} ms per cycle = "
        f"{ls['floor']['over_round_trip']:.2f} x the round trip; the real loop costs "
        f"{ls['floor']['cycle_over_floor']:.2f} x its floor",
        f"[{label}] of a cycle: the nodes' own work, summed, {c['total']:.3f} ms (ECU {c['ecu']:.3f}, "
        f"corner {c['plant']:.3f}, VCU {c['vcu']:.3f}; in one process, no bus), the bus and "
        f"the scheduler the other {ls['cycle_ms'] - c['total']:.3f} ms; a cycle is a round "
        f"trip plus that work at least: {bound:.2f} x the round trip",
        *_anatomy_line(label, ls),
    ]
    return lines


def _attributed(acc: dict) -> str:
    """The terminal form of :func:`bench._stall_witness.account`."""
    if not acc.get("attributable"):
        return f"not attributed ({acc.get('why')})"
    text = (f"inside a machine stall: {acc['in_a_machine_stall']} of "
            f"{acc['logged'] - acc['not_covered']} logged (by chance "
            f"{acc['chance_per_overrun']:.3f} per overrun)")
    if acc["not_covered"]:
        text += f", {acc['not_covered']} outside the witnessed time"
    return text


def report_lines(fig: dict) -> list[str]:
    lines = [f"default bus: {fig['bus']}, scenario {fig['scenario']}"]
    for interface, bus_fig in fig["buses"].items():
        lines += _bus_lines(interface, bus_fig, fig["node_compute_ms_per_cycle"])
    for other, ratio in fig.get("default_cycle_over_other_round_trip", {}).items():
        lines.append(f"default-bus lockstep cycle = {ratio:.2f} x the bare round trip of {other}; "
                     f"voltage frames identical across buses: "
                     f"{fig['voltage_frames_identical_across_buses']}")
    if "realtime" in fig:
        r = fig["realtime"]
        e = r["ecu"]
        b = fig.get("realtime_timer_baseline")
        if b:
            lines.append(
                f"control, a 1 kHz task with no bus, fixed work of {b['work_s'] * 1e3:.3f} ms "
                f"CPU ({b['scheduler']}): jitter p50 {b['jitter_p50_ms']:.3f} p99 "
                f"{b['jitter_p99_ms']:.3f} max {b['jitter_max_ms']:.3f} ms, overruns "
                f"{b['overruns']}{cause_text(b)}, missed releases {b['missed_releases']} of "
                f"{b['cycles']}{work_text(b)}")
            if b.get("machine_stalls"):
                lines.append(
                    f"machine stalls meanwhile, no HIL running (the control): "
                    f"{stall_text(b['machine_stalls'])}; timer overruns "
                    f"{_attributed(b['overruns_in_machine_stalls'])}")
            if b.get("witness_error"):
                lines.append(f"baseline: {b['witness_error']}")
        if e:
            lines.append(
                f"realtime {r['duration_s']:.0f} s ({r['scheduler']}): ECU jitter p50 "
                f"{e['jitter_p50_ms']:.3f} p99 {e['jitter_p99_ms']:.3f} max {e['jitter_max_ms']:.3f} ms, "
                f"overruns {e['overruns']} ({r['ecu_overruns_with_a_corner_overrun_within_5_ms']} of "
                f"the first {len(e.get('overrun_releases_s', []))} logged within 5 ms of a corner "
                f"overrun; by cause{cause_text(e) or ' (none diagnosed)'}), missed releases "
                f"{e['missed_releases']} of {e['cycles']}{work_text(e)} "
                f"(goal p99 <= {GOAL_P99_MS} ms, 0 overruns: {'met' if r['goal_met'] else 'missed'})"
            )
        if r.get("machine_stalls"):
            first = r["machine_stalls"][0]
            lines.append(
                f"machine stalls in the same {first['duration_s']:.0f} s (a {first['scheduler']} "
                f"witness per CPU, woken every {WITNESS_PERIOD_MS:.4f} ms, late > "
                f"{WITNESS_THRESHOLD_MS:.1f} ms): {stall_text(r['machine_stalls'])}; ECU overruns "
                f"{_attributed(r['ecu_overruns_in_machine_stalls'])}; corner overruns "
                f"{_attributed(r['plant_overruns_in_machine_stalls'])}")
        if r.get("witness_error"):
            lines.append(f"realtime: {r['witness_error']}")
        v = r["vs_closed_loop"]
        lines.append(
            f"realtime vs closed loop: {v['voltage_frames_differing']} voltage frames differ "
            f"(first at cycle {v['first_differing_cycle']}), max |dV| "
            f"{v['max_abs_voltage_diff_v']} V, max |dF| {v['max_abs_force_diff_n']} N; "
            f"ECU FAULT episodes {r['fault_episodes']}; metrics within the realtime tolerance "
            f"{v['within_tolerance']}"
        )
        if r["error"]:
            lines.append(f"realtime run error: {r['error']}")
    return lines


def run(args: argparse.Namespace) -> int:
    fig = measure(args)
    for line in report_lines(fig):
        print(line)
    if args.json is not None:
        args.json.write_text(json.dumps(fig, indent=2) + "\n")
    return 0
