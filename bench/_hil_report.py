"""The terminal report of `emb-hil bench hil`: one line per figure of :func:`report_lines`.

Reads the figures dict the measurement builds (round trips and cycles in ms, the
lockstep rate in simulated s per wall s, the realtime jitter in ms) and says for each
goal whether it was met.
"""

from __future__ import annotations

from bench._hil_lockstep import GOAL_RATIO
from bench._hil_realtime import GOAL_P99_MS
from bench._stall_witness import DEFAULT_PERIOD_S, DEFAULT_THRESHOLD_S, stall_text
from hil.nodes.vcu import REQUEST_EVERY
from hil.run.summary import cause_text, work_text

WITNESS_PERIOD_MS = DEFAULT_PERIOD_S * 1e3
WITNESS_THRESHOLD_MS = DEFAULT_THRESHOLD_S * 1e3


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
