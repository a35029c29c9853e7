"""The injected-fault section of an `emb-hil run` summary (only with ``--fault``).

:func:`fault_summary` gathers, per node and fault, what its fault wrapper did (frames
matched and affected, per action) and measures the ECU's ``reaction`` in ECU cycles
from the first affected frame: its state change (its own state history, exact cycles),
the first ECU_Status reporting it on the bus, the first ECU_VoltageCmd on the bus with
0 V and DriveEnable 0, the return to the state before, and the corner driver watchdog
trips.
"""

from __future__ import annotations

from typing import Any

from hil.nodes.factory import NodeOptions
from hil.nodes.monitor import BusMonitor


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
