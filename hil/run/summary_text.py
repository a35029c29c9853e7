"""The terminal lines of an `emb-hil run` summary (and of the bench's timing figures).

:func:`terminal_lines` renders the summary dict of :func:`hil.run.summary.build_summary`
as a few human lines: cycles and rates, frames per identifier, injected faults and the
ECU's reaction, ECU states, task timing (ms), metrics and the closed-loop comparison.
"""

from __future__ import annotations

from typing import Any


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
        f"scenario {summary['scenario']}  mode {summary['mode']}  ecu {summary['ecu_impl']}  "
        f"bus {summary['bus']}",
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
    if m.get("note"):
        lines.append(f"metrics: {m['note']}")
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
