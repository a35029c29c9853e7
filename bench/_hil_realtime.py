"""The realtime measurement of `emb-hil bench hil`: the ECU task's timing on the wall clock.

:func:`realtime_figures` runs the control first (:func:`timer_baseline`: a 1 kHz task
with no bus and ``--control-work`` s of fixed work per cycle, :mod:`bench._timer_baseline`),
then ``--realtime-duration`` s of the realtime loop, and gives the ECU task's period
jitter, release latency, overruns and missed releases (ms; goal :data:`GOAL_P99_MS`
p99 jitter and 0 overruns) and how far the trajectory is from the one-process closed
loop. With ``--witness`` a stall witness per CPU (:mod:`bench._stall_witness`) runs
during both and the overruns inside a stall of the machine are counted.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys

from bench._stall_witness import account, stall_summary, witnessed
from hil.nodes.factory import NodeOptions
from hil.run.loop import RunConfig, run_hil
from hil.run.summary import build_summary
from hil.timing.placement import available_cpus

#: the goal: the realtime ECU task's period jitter p99 at most this (ms), 0 overruns
GOAL_P99_MS = 0.2
WITNESS_EXTRA_S = 8.0  # the run's start (processes, warm-up) and end around the schedule
#: the control task's fixed work per cycle (s): about the ECU's median work CPU per
#: realtime tick, which `emb-hil run --mode realtime` reports (timing ecu: work CPU p50)
CONTROL_WORK_S = 7.5e-5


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


def realtime_figures(args: argparse.Namespace) -> dict:
    """The control (``realtime_timer_baseline``) and the realtime run (``realtime``) for
    ``--realtime-duration`` s each, with the stall witnesses' account when ``--witness``."""
    out: dict = {}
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
