"""The lockstep measurement of `emb-hil bench hil`: the loop against its bus's round trip.

:func:`lockstep_on` starts a fresh bus, measures the bare round trip around a lockstep
`emb-hil run` of ``--duration`` simulated seconds and the loop's floor (null nodes,
:mod:`bench._loop_floor`), and gives the cycle in ms and over the round trip (goal
:data:`GOAL_RATIO`). :func:`node_compute_ms` is the nodes' own work per cycle (ms), in
one process, without a bus: the bound (round trip + work) / round trip.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from bench._cycle_anatomy import cycle_anatomy
from bench._hil_round_trip import bare_round_trip, mean_median
from bench._loop_floor import loop_floor
from hil.bus.managed import start_managed_bus
from hil.bus.selection import BusSpec
from hil.nodes.factory import NodeOptions
from hil.process.supervisor import Supervisor
from hil.run.loop import RunConfig, run_hil
from hil.run.summary import build_summary
from hil.timing.placement import lockstep_spin, plan_for

#: the goal: a lockstep cycle at most this many bare round trips (placed alike)
GOAL_RATIO = 1.25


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
    free_ms = mean_median(before, after)
    rtt = {"before": before, "after": after, "free_median_ms": free_ms, "with_2_listeners": loaded}
    if alike_before and alike_after:
        rtt["placed_alike"] = {"before": alike_before, "after": alike_after,
                               "median_ms": mean_median(alike_before, alike_after)}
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
