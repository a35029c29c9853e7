"""The summary of an `emb-hil run`: JSON-ready dict, terminal lines, plot.

Built from what the bus carried (:class:`hil.nodes.monitor.BusMonitor`) and what the
nodes report (their frame counts, E2E/timeout counters and task timing):

* ``metrics``: the control metrics of `emb-hil sim` (:mod:`hil.sim.metrics`) computed on
  the bus trajectory (``bus``: the scenario's command at k T, the clamp force carried by
  CORNER_ClampForce, the voltage of ECU_VoltageCmd; one sample per ECU cycle), the
  same on the one-process closed loop of the same scenario (``closed_loop``, run here
  with the full ECU task), their difference, and whether the ECU_VoltageCmd payload
  sequences are identical (lockstep: they are); ``within_tolerance`` checks the
  metrics against :data:`REALTIME_TOLERANCE`;
* ``frames``: per identifier, frames seen on the bus, sent by their sender, received
  by each receiver, lost (alive-counter gaps seen by the monitor, and sent minus
  received per receiver), E2E CRC errors seen by the monitor and the receiving COM
  layer's own counts (``receiver_checks``: E2E errors, range/length errors, cycles
  timed out, valid frames);
* ``ecu_state_history``: ECU_Status state transitions (cycle, time, state);
* ``timing``: realtime period jitter p50/p99/max, release latency, overruns per node,
  the first overruns diagnosed from the task's own clocks (``overrun_causes``,
  :func:`hil.timing.clock.overrun_cause`);
* ``voltage_frames_sha256``: digest of the ECU_VoltageCmd payload sequence (two
  lockstep runs of one scenario give the same digest);
* ``wall_s``, ``sim_s``, ``sim_s_per_wall_s``;
* ``faults`` (only with ``--fault``): the plan, per node and fault what its wrapper
  did (frames matched, affected, per action: dropped / flipped / delayed / ...; first
  and last affected frame with its cycle and time) and the ``reaction`` in ECU cycles
  from the first affected frame: the ECU's state change (its own state history, exact
  cycles), the first ECU_Status reporting it on the bus, the first ECU_VoltageCmd on
  the bus with 0 V and DriveEnable 0, the return to the state before, and the corner
  driver watchdog trips. Only the listener's bus is never wrapped: ``frames`` is the
  wire (after the senders' faults).

Realtime tolerance (:data:`REALTIME_TOLERANCE`), from six realtime runs of paper-fig7 on
the default bus on a shared, loaded 2-vCPU VM (2026-12-13): in the five runs without an
ECU FAULT episode the differences to the closed loop were |dIAE| <= 4.2 %, |dRMSE| <=
1.1 %, overshoot <= 1.2 pp, rise time 0 ms, steady-state error <= 65 N (0.65 % of
10 kN), max |voltage| 0 V, settling time up to +0.31 s. A realtime run in which a stall
of the bus or of the machine tripped the ECU's sensor timeout (FAULT, 0 V until
recovery; 1 of 6 runs there) can fall outside the tolerance, the FAULT being the
designed reaction, and the summary says which.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path
from typing import Any

import numpy as np

from firmware_model.scaling import CLAMP_FORCE, VOLTAGE
from hil.sim.closed_loop import run_closed_loop
from hil.sim.metrics import tracking_metrics
from hil.nodes.factory import NodeOptions
from hil.nodes.corner import CornerNode
from hil.nodes.ecu import EcuNode
from hil.sim.loop_adapter import FullEcuCycle
from hil.nodes.monitor import BusMonitor
from hil.nodes.vcu import VcuNode
from hil.scenarios import get_scenario
from plant.corner import BrakeCorner
from plant.params import load_params

SENDERS = {0x0A0: "ecu", 0x0B0: "plant", 0x0C0: "plant", 0x100: "vcu", 0x180: "ecu"}
_RX_IDS = {"plant": CornerNode.rx_ids, "ecu": EcuNode.rx_ids, "vcu": VcuNode.rx_ids}
#: the nodes that receive each frame: those whose ``rx_ids`` name it (the VCU takes
#: CORNER_MotorState as the clock of a lockstep run, hil.nodes.vcu)
RECEIVERS = {fid: tuple(role for role, ids in _RX_IDS.items() if fid in ids) for fid in SENDERS}


def voltage_digest(frames: list[bytes]) -> str:
    h = hashlib.sha256()
    for data in frames:
        h.update(bytes([len(data)]) + data)
    return h.hexdigest()


def _frames(monitor: BusMonitor, node_stats: dict[str, dict]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, bus in monitor.frame_summary().items():
        if key == "unknown":
            out[key] = bus
            continue
        fid = int(key, 16)
        sender = SENDERS.get(fid)
        sent = node_stats.get(sender, {}).get("sent", {}).get(key) if sender else None
        received = {
            r: node_stats.get(r, {}).get("received", {}).get(key, 0)
            for r in RECEIVERS.get(fid, ())
            if r in node_stats
        }
        entry = dict(bus)
        entry["on_bus"] = entry.pop("frames")
        entry["sent"] = sent
        entry["received"] = received
        if sent is not None:
            entry["lost"] = {r: sent - n for r, n in received.items()}
        checks = {
            r: node_stats[r]["rx_checks"][entry["name"]]
            for r in RECEIVERS.get(fid, ())
            if entry["name"] in node_stats.get(r, {}).get("rx_checks", {})
        }
        if checks:
            # the receiving COM layer's own verdict (E2E, range, length, timeouts)
            entry["receiver_checks"] = checks
        out[key] = entry
    return out


def _reaction(inject_cycle: int | None, monitor: BusMonitor,
              node_stats: dict[str, dict]) -> dict[str, Any]:
    """Cycles from the first affected frame to the ECU's reaction (see module doc)."""
    ecu_hist = node_stats.get("ecu", {}).get("state_history", [])
    out: dict[str, Any] = {
        "injection_cycle": inject_cycle,
        "corner_watchdog_trips": node_stats.get("plant", {}).get("watchdog_trips"),
        "ecu_final_state": node_stats.get("ecu", {}).get("final_state"),
    }
    if inject_cycle is None:
        return out
    before = [h for h in ecu_hist if h["cycle"] < inject_cycle]
    state_before = before[-1]["state"] if before else None
    change = next((h for h in ecu_hist if h["cycle"] >= inject_cycle
                   and h["state"] != state_before), None)
    out["ecu_state_before"] = state_before
    out["ecu_reaction_state"] = change["state"] if change else None
    out["ecu_reaction_cycle"] = change["cycle"] if change else None
    out["ecu_reaction_after_cycles"] = change["cycle"] - inject_cycle if change else None
    reported = recovered = None
    if change is not None:
        reported = next((h["cycle"] for h in monitor.state_history
                         if h["cycle"] >= change["cycle"] and h["state"] == change["state"]), None)
        recovered = next((h["cycle"] for h in ecu_hist if h["cycle"] > change["cycle"]
                          and h["state"] == state_before), None)
    out["reported_on_bus_cycle"] = reported
    out["reported_after_cycles"] = None if reported is None else reported - inject_cycle
    traj = monitor.trajectory
    zero = next((k for k in range(inject_cycle, len(traj.voltage_raw))
                 if traj.voltage_raw[k] == 0 and traj.drive_enable[k] == 0), None)
    # k-th ECU_VoltageCmd on the bus (= ECU cycle k unless voltage frames were dropped)
    out["zero_voltage_frame"] = zero
    out["zero_voltage_after_cycles"] = None if zero is None else zero - inject_cycle
    out["recovered_cycle"] = recovered
    out["recovered_after_cycles"] = None if recovered is None else recovered - inject_cycle
    return out


#: what each fault action does to a frame, for the per-node totals
ACTION_TOTALS = {"drop": "dropped", "flip": "flipped", "delay": "delayed",
                 "freeze": "counter_frozen", "repeat": "repeated", "skip": "counter_skipped",
                 "stuck": "stuck", "babble": "babble_events"}


def fault_summary(monitor: BusMonitor, options: NodeOptions,
                  node_stats: dict[str, dict]) -> dict[str, Any] | None:
    """The injected-fault section of the summary (None without ``--fault``)."""
    plan = options.fault_plan
    if plan is None:
        return None
    injected = []
    per_node: dict[str, dict[str, int]] = {}
    for role, stats in node_stats.items():
        report = stats.get("faults")
        if not report:
            continue
        totals = per_node.setdefault(role, {})
        for fault in report["faults"]:
            if not fault["matched"]:
                continue  # this node never sent/received a frame the fault matches
            injected.append({"node": role, **fault})
            for action, n in fault["actions"].items():
                key = ACTION_TOTALS.get(action, action)
                totals[key] = totals.get(key, 0) + n
            if "babble_frames" in fault:
                totals["babble_frames"] = totals.get("babble_frames", 0) + fault["babble_frames"]
    cycles = [f["first"]["cycle"] for f in injected
              if f["first"] is not None and f["first"]["cycle"] is not None]
    return {
        "spec": list(options.faults),
        "plan": plan.describe(),
        "seed": plan.seed,
        "per_node": per_node,
        "injected": injected,
        "reaction": _reaction(min(cycles) if cycles else None, monitor, node_stats),
    }


def _bus_metrics(voltage_raw: list[int], force_raw: list[int], options: NodeOptions) -> dict:
    """The `emb-hil sim` metrics (hil.sim.metrics) on one sample per ECU cycle k = 0..n-1:
    the scenario's command at k T, the clamp force as carried by CORNER_ClampForce
    (1 N) and the voltage commands of ECU_VoltageCmd."""
    scenario = get_scenario(options.scenario)
    n = len(voltage_raw)
    t_s = np.arange(n) * options.period_s
    command_n = np.array([scenario.request_n(k * options.period_s) for k in range(n)])
    force_n = np.asarray(force_raw, dtype=float) * CLAMP_FORCE.lsb
    voltage_v = np.asarray(voltage_raw, dtype=float) * VOLTAGE.lsb
    return tracking_metrics(t_s, command_n, force_n, voltage_v, scenario.settle_from_s)


def reference_closed_loop(options: NodeOptions) -> tuple[list[int], list[int], list[bytes]]:
    """The one-process closed loop (hil.sim.closed_loop) of the same scenario and duration
    with the full ECU task (:class:`hil.sim.loop_adapter.FullEcuCycle`): voltage
    raw, measured force raw (cycles 0..n-1), ECU_VoltageCmd payloads."""
    scenario = dataclasses.replace(get_scenario(options.scenario), duration_s=options.duration_s)
    adapter = FullEcuCycle(tables_path=options.tables_path)
    corner = BrakeCorner(load_params(options.params_path))
    result = run_closed_loop(scenario, adapter, corner)
    n = len(result.voltage_raw)
    return ([int(v) for v in result.voltage_raw], [int(f) for f in result.measured_force_raw[:n]],
            adapter.voltage_frames)


#: Documented agreement of a realtime run with the closed loop (same scenario), for runs
#: without an ECU FAULT episode (measured: docs in the module docstring). Relative
#: bounds are fractions of the closed loop's value; settling time is reported, not
#: bounded (the 2 % band entry moves with single late frames).
REALTIME_TOLERANCE: dict[str, tuple[str, float]] = {
    "iae_n_s": ("relative", 0.05),
    "rmse_n": ("relative", 0.02),
    "overshoot_pct": ("absolute", 1.5),
    "rise_time_s": ("absolute", 0.002),
    "steady_state_error_n": ("peak_fraction", 0.01),
    "max_abs_voltage_v": ("absolute", 0.5),
}


def tolerance_check(bus: dict, ref: dict, peak_n: float) -> list[str]:
    """Metrics of ``bus`` outside :data:`REALTIME_TOLERANCE` of ``ref`` (names + why)."""
    bad = []
    for key, (kind, bound) in REALTIME_TOLERANCE.items():
        a, b = bus.get(key), ref.get(key)
        if a is None or b is None:
            if a != b:
                bad.append(f"{key}: {a} vs {b}")
            continue
        limit = {"relative": abs(b) * bound, "absolute": bound,
                 "peak_fraction": peak_n * bound}[kind]
        if abs(a - b) > limit:
            bad.append(f"{key}: {a:.4g} vs {b:.4g} (limit +-{limit:.4g})")
    return bad


def _metrics(monitor: BusMonitor, options: NodeOptions, reference: bool) -> dict[str, Any]:
    traj = monitor.trajectory
    if not traj.voltage_raw:
        return {"bus": None}
    out: dict[str, Any] = {"bus": _bus_metrics(traj.voltage_raw, traj.force_raw, options)}
    if reference and monitor.voltage_count == options.cycles:
        ref_v, ref_f, ref_frames = reference_closed_loop(options)
        ref = _bus_metrics(ref_v, ref_f, options)
        out["closed_loop"] = ref
        out["delta_bus_minus_closed_loop"] = {
            k: (None if out["bus"][k] is None or ref[k] is None else out["bus"][k] - ref[k])
            for k in ref
        }
        scenario = get_scenario(options.scenario)
        peak = max(scenario.request_n(k * options.period_s) for k in range(options.cycles))
        violations = tolerance_check(out["bus"], ref, peak)
        out["tolerance"] = {k: {"kind": kind, "bound": b} for k, (kind, b) in
                            REALTIME_TOLERANCE.items()}
        out["within_tolerance"] = not violations
        out["tolerance_violations"] = violations
        diff = [k for k, (a, b) in enumerate(zip(monitor.voltage_frames, ref_frames)) if a != b]
        out["voltage_frames_equal_closed_loop"] = monitor.voltage_frames == ref_frames
        out["voltage_frames_differing"] = len(diff)
        out["first_differing_cycle"] = diff[0] if diff else None
        out["max_abs_voltage_diff_v"] = max(
            (abs(a - b) * VOLTAGE.lsb for a, b in zip(traj.voltage_raw, ref_v)), default=0.0
        )
        out["max_abs_force_diff_n"] = max(
            (abs(a - b) * CLAMP_FORCE.lsb for a, b in zip(traj.force_raw, ref_f)), default=0.0
        )
    return out


def build_summary(result, cfg, reference: bool = True) -> dict[str, Any]:  # noqa: ANN001
    """The summary dict of a :class:`hil.run.loop.RunResult` for :class:`hil.run.loop.RunConfig`."""
    monitor: BusMonitor = result.monitor
    options: NodeOptions = cfg.options
    sim_s = monitor.voltage_count * options.period_s
    timing = {
        role: stats["timing"] for role, stats in result.node_stats.items() if "timing" in stats
    }
    summary: dict[str, Any] = {
        "scenario": options.scenario,
        "mode": cfg.mode,
        "bus": result.bus_description,
        "cycles_planned": options.cycles,
        "cycles_completed": monitor.voltage_count,
        "sim_s": sim_s,
        "wall_s": result.wall_s,
        "loop_wall_s": result.loop_wall_s,
        "phases_s": result.phases_s,
        "placement": result.placement or {},
        # how the processes waited (hil.timing.placement): the nodes' lockstep busy-polling (s,
        # their own stats) and the recorder's nap (s, 0: it blocked on the bus)
        "waiting": {
            # threads of --bus virtual never busy-poll (hil.run.hosts.ThreadNodes)
            "lockstep_spin_s": {role: s.get("lockstep_spin_s", 0.0)
                                for role, s in sorted(result.node_stats.items())},
            "recorder_nap_s": result.recorder_nap_s,
        },
        "sim_s_per_wall_s": sim_s / result.loop_wall_s if result.loop_wall_s > 0 else None,
        "ok": result.error is None,
        "error": result.error,
        "voltage_frames_sha256": voltage_digest(monitor.voltage_frames),
        "metrics": _metrics(monitor, options, reference),
        "frames": _frames(monitor, result.node_stats),
        "ecu_state_history": monitor.state_history,
        "timing": timing,
        "nodes": result.node_stats,
    }
    faults = fault_summary(monitor, options, result.node_stats)
    if faults is not None:
        summary["faults"] = faults
    return summary


def write_json(summary: dict[str, Any], path: Path) -> None:
    Path(path).write_text(json.dumps(summary, indent=2, sort_keys=False) + "\n")


def cause_text(timing: dict) -> str:
    """``" (slept late 3, long work 1)"``: the diagnosed overruns by cause (hil.timing.clock)."""
    causes = {c: n for c, n in (timing.get("overrun_causes") or {}).items() if n}
    if not causes:
        return ""
    return " (" + ", ".join(f"{c} {n}" for c, n in causes.items()) + ")"


def work_text(timing: dict) -> str:
    """``", work CPU p50 0.050 p99 0.120 max 1.400 ms (3 cycles > 0.25 ms)"``: the CPU time
    of the task's work per cycle (hil.timing.diagnosis); "" when not measured."""
    if "work_cpu_p50_ms" not in timing:
        return ""
    return (f", work CPU p50 {timing['work_cpu_p50_ms']:.3f} p99 {timing['work_cpu_p99_ms']:.3f} "
            f"max {timing['work_cpu_max_ms']:.3f} ms ({timing['work_cpu_cycles_over']} cycles > "
            f"{timing['work_cpu_over_ms']:.2f} ms)")


def terminal_lines(summary: dict[str, Any]) -> list[str]:
    """A few human lines for stderr/stdout."""
    lines = [
        f"scenario {summary['scenario']}  mode {summary['mode']}  bus {summary['bus']}",
        f"cycles {summary['cycles_completed']}/{summary['cycles_planned']}  "
        f"sim {summary['sim_s']:.3f} s  loop {summary['loop_wall_s']:.2f} s  "
        f"({summary['sim_s_per_wall_s'] or 0:.2f} sim s / wall s)  total wall "
        f"{summary['wall_s']:.2f} s",
    ]
    for key, f in summary["frames"].items():
        if key == "unknown":
            lines.append(f"unknown frames: {f}")
            continue
        lost = f.get("lost", {})
        rx_e2e = {r: c.get("e2e_errors", 0) for r, c in f.get("receiver_checks", {}).items()}
        lines.append(
            f"{key} {f['name']:<18} bus {f['on_bus']:>6}  sent {f['sent']}  "
            f"recv {f['received']}  lost(counter) {f['lost_counter_gaps']}  "
            f"lost(sent-recv) {lost}  e2e(bus) {f['e2e_crc_errors']}  e2e(receiver) {rx_e2e}"
        )
    lines.extend(fault_lines(summary.get("faults")))
    states = " -> ".join(f"{s['state']}@{s['t_s']:.3f}s" for s in summary["ecu_state_history"])
    lines.append(f"ECU states: {states or '(no ECU_Status seen)'}")
    for role, t in summary["timing"].items():
        lines.append(
            f"timing {role}: period {t['period_ms']:.1f} ms  jitter p50 {t['jitter_p50_ms']:.3f} "
            f"p99 {t['jitter_p99_ms']:.3f} max {t['jitter_max_ms']:.3f} ms  "
            f"overruns {t['overruns']}/{t['cycles']}{cause_text(t)}{work_text(t)}"
        )
    m = summary.get("metrics") or {}
    if m.get("bus"):
        lines.append("metrics (bus): " + ", ".join(
            f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}" for k, v in m["bus"].items()))
    if "voltage_frames_equal_closed_loop" in m:
        lines.append(
            f"vs one-process closed loop: voltage frames identical "
            f"{m['voltage_frames_equal_closed_loop']} ({m['voltage_frames_differing']} differ), "
            f"max |dV| {m['max_abs_voltage_diff_v']:.2f} V, max |dF| {m['max_abs_force_diff_n']:.0f} N; "
            f"metrics within the realtime tolerance {m['within_tolerance']}"
            + (f" ({'; '.join(m['tolerance_violations'])})" if m["tolerance_violations"] else ""))
    if summary["error"]:
        lines.append(f"FAILED: {summary['error']}")
    return lines


def fault_lines(faults: dict[str, Any] | None) -> list[str]:
    """Terminal lines of the injected-fault section (none without faults)."""
    if not faults:
        return []
    lines = [f"faults: {faults['plan']}"]
    for f in faults["injected"]:
        first = f["first"] or {}
        where = (f" first at frame {first['frame_index']}"
                 + (f" (cycle {first['cycle']})" if first.get("cycle") is not None else "")
                 if first else "")
        lines.append(f"  {f['node']} {f['direction']} {f['fault']}: matched {f['matched']}, "
                     f"affected {f['affected']} {f['actions']}{where}")
    for role, totals in faults["per_node"].items():
        if totals:
            lines.append(f"  {role} totals: " + ", ".join(f"{k} {v}" for k, v in totals.items()))
    r = faults["reaction"]
    if r.get("injection_cycle") is not None:
        def after(key: str) -> str:
            v = r.get(key)
            return "-" if v is None else f"+{v}"
        lines.append(
            f"  reaction from cycle {r['injection_cycle']}: ECU {r.get('ecu_state_before')} -> "
            f"{r.get('ecu_reaction_state') or '(no change)'} {after('ecu_reaction_after_cycles')}, "
            f"0 V/DriveEnable 0 on bus {after('zero_voltage_after_cycles')}, ECU_Status "
            f"{after('reported_after_cycles')}, recovered {after('recovered_after_cycles')} "
            f"cycles; corner watchdog trips {r.get('corner_watchdog_trips')}")
    return lines


def plot(summary_monitor: BusMonitor, options: NodeOptions, path: Path, title: str) -> None:
    """Clamp force (request, measured) and voltage over simulated time; ECU states."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    traj = summary_monitor.trajectory
    t = [k * options.period_s for k in range(len(traj.voltage_raw))]
    fig, (ax_f, ax_v) = plt.subplots(2, 1, sharex=True, figsize=(9, 6.5))
    ax_f.plot(t, [CLAMP_FORCE.to_physical(r) / 1e3 for r in traj.request_raw],
              "--", label="request (VCU_BrakeRequest)")
    ax_f.plot(t, [CLAMP_FORCE.to_physical(r) / 1e3 for r in traj.force_raw],
              label="measured (CORNER_ClampForce)")
    ax_f.set_ylabel("clamp force [kN]")
    ax_f.set_title(title)
    ax_f.grid(True)
    ax_f.legend(loc="best")
    ax_v.plot(t, [VOLTAGE.to_physical(r) for r in traj.voltage_raw], color="C2",
              label="motor voltage (ECU_VoltageCmd)")
    for i, s in enumerate(summary_monitor.state_history):
        ax_v.axvline(s["t_s"], color="0.5", lw=0.8, ls=":")
        ax_v.annotate(f"ECU {s['state']}", (s["t_s"], 0.97 - 0.3 * (i % 2)),
                      xycoords=("data", "axes fraction"), fontsize=8, rotation=90,
                      va="top", ha="right", color="0.3")
    ax_v.set_xlabel("simulated time [s] (ECU cycle x 1 ms)")
    ax_v.set_ylabel("voltage [V]")
    ax_v.grid(True)
    ax_v.legend(loc="best")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
