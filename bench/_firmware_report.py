"""`emb-hil bench firmware`: the terminal lines and the markdown table of its JSON.

:func:`report_lines` gives a few lines per section (goal met / NOT met), :func:`rows`
the table's rows in the columns of `emb-hil bench all`'s page (figure, value,
baseline, ratio, goal, met) and :func:`markdown_table` the table under one line saying
by which command and on which machine the figures were made.
"""

from __future__ import annotations

import shlex

SECTIONS = ("host", "random", "lockstep", "target", "realtime")
Row = tuple[str, str, str, str, str, bool | None]


def _met(ok: bool) -> str:
    return "met" if ok else "NOT met"


def _us(ns: float) -> str:
    return f"{ns / 1e3:.2f} us" if ns >= 1e3 else f"{ns:.1f} ns"


def _pct(share: float) -> str:
    return f"{100 * share:.2f} %"


def _host_lines(h: dict) -> list[str]:
    return [
        f"host     {h['scenario']} closed-loop traffic: {h['cycles']} cycles ({h['rx_frames']} frames "
        f"in, {h['tx_frames']} out), each implementation on a fresh task, best of {h['repeats']}",
        f"         Python EcuTask.step {_us(h['python_ns_per_cycle'])} per cycle (baseline); "
        f"CEcuTask.step {_us(h['c_wrapper_ns_per_cycle'])} ({h['python_over_c_wrapper']:.1f}x faster); "
        f"bare ecu_step in a C loop {_us(h['c_loop_ns_per_cycle'])} "
        f"({h['python_over_c_loop']:.0f}x faster)",
        f"         goal bare ecu_step >= {h['goal_python_over_c_loop']:.0f}x faster with identical "
        f"frames: {_met(h['goal_met'])} (transmitted frames identical in every cycle: "
        f"{h['outputs_identical']}, {h['differing_cycles']} cycles differ)",
    ]


def _random_lines(r: dict) -> list[str]:
    return [f"random   {r['cycles']} cycles of seeded random traffic (seed {r['seed']}): "
            f"{r['mismatches']} mismatching cycles, goal 0: {_met(r['goal_met'])}; "
            f"{r['wall_s']:.1f} s ({r['us_per_cycle']:.0f} us per cycle, both ECUs and the "
            "state comparison)"]


def _lockstep_lines(s: dict) -> list[str]:
    p, c = s["python"], s["c"]
    sha = ", ".join(h[:16] for h in s["voltage_frames_sha256"]["c"])
    return [
        f"lockstep emb-hil run --scenario {s['scenario']}, --runs {s['runs']} of each, interleaved (medians): "
        f"--ecu c loop {c['loop_wall_s_median']:.3f} s ({c['sim_s_per_wall_s_median']:.3f} sim s "
        f"per wall s), --ecu python {p['loop_wall_s_median']:.3f} s "
        f"({p['sim_s_per_wall_s_median']:.3f}; baseline): python / c {s['python_over_c_loop_wall']:.2f}x",
        f"         voltage frames identical across implementations and runs: "
        f"{s['voltage_frames_identical']} (sha256 {sha}...): {_met(s['goal_met'])}",
    ]


def _target_lines(t: dict) -> list[str]:
    return [
        f"target   Cortex-M4: flash {t['flash_bytes']} B ({_pct(t['flash_share_of_goal'])} of "
        f"{t['goal_flash_bytes']}), RAM {t['ram_bytes']} B ({_pct(t['ram_share_of_goal'])} of "
        f"{t['goal_ram_bytes']}), stack {t['stack_worst_bytes']} B worst "
        f"({_pct(t['stack_share_of_goal'])} of {t['goal_stack_bytes']})",
        f"         QEMU: {t['cycles_compared']} cycles of {t['logs']} logs, {t['frames_compared']} "
        f"frames compared, {t['differing_frames']} differing; instructions per ecu_step max "
        f"{t['instructions_per_ecu_step_max']}, mean {t['instructions_per_ecu_step_mean']:.1f}: "
        f"{_pct(t['worst_share_of_1_ms'])} / {_pct(t['mean_share_of_1_ms'])} of "
        f"{t['budget_instructions_per_1_ms']} (1 ms at 168 MHz; instructions, not clock cycles)",
        f"         goals flash <= 16 KiB, RAM <= 2 KiB, stack <= 512 B, worst <= "
        f"{_pct(t['goal_worst_share'])}, 0 differing: {_met(t['goal_met'])}",
    ]


def _realtime_lines(r: dict) -> list[str]:
    ct, e = r["cyclictest"], r["ecu"]
    late = ct["late_wakeups"]
    return [
        f"realtime cyclictest -p {r['rt_priority']} -i 1000 (baseline): {ct['wakeups']} wake-ups, max "
        f"{ct['latency_max_us']} us, {late} at >= {ct['late_threshold_us']} us ({ct['histogram_overflows']} beyond the "
        "2000 us histogram)",
        f"         emb-hil run --mode realtime --ecu c, {r['duration_s']:g} s ({e['scheduler']}): "
        f"{e['cycles']} cycles, overruns {e['overruns']}, jitter p99 {e['jitter_p99_ms']:.3f} max "
        f"{e['jitter_max_ms']:.3f} ms, release latency max {e['release_latency_max_ms']:.3f} ms, "
        f"FAULT episodes {e['fault_episodes']}, ok {e['ok']}",
        f"         goal ECU overruns ({e['overruns']}) <= cyclictest's late wake-ups ({late}): "
        f"{_met(r['goal_met'])}",
    ]


_LINES = {"host": _host_lines, "random": _random_lines, "lockstep": _lockstep_lines,
          "target": _target_lines, "realtime": _realtime_lines}


def report_lines(fig: dict) -> list[str]:
    """The terminal report: per section its lines, ``skipped`` or ``FAILED``."""
    out = []
    for name in SECTIONS:
        s = fig.get(name)
        if s is None:
            continue
        if "error" in s:
            out.append(f"{name:8s} FAILED: {s['error']}")
        elif "skipped" in s:
            out.append(f"{name:8s} skipped: {s['skipped']}")
        else:
            out += _LINES[name](s)
    return out


def rows(fig: dict) -> list[Row]:
    """The table's rows: (figure, value, baseline, ratio, goal, met)."""
    out: list[Row] = []
    h = fig.get("host", {})
    if "python_ns_per_cycle" in h:
        base = f"Python EcuTask.step {_us(h['python_ns_per_cycle'])}"
        out += [
            (f"host: bare ecu_step in a C loop, per cycle ({h['cycles']} paper-fig7 cycles)",
             _us(h["c_loop_ns_per_cycle"]), base, f"{h['python_over_c_loop']:.0f}x faster",
             f">= {h['goal_python_over_c_loop']:.0f}x", h["python_over_c_loop"] >= h["goal_python_over_c_loop"]),
            ("host: CEcuTask.step (the cffi wrapper), per cycle", _us(h["c_wrapper_ns_per_cycle"]),
             base, f"{h['python_over_c_wrapper']:.1f}x faster", "-", None),
            ("host: transmitted frames of the three identical", f"{h['outputs_identical']} "
             f"({h['differing_cycles']} of {h['cycles']} cycles differ)", "-", "-", "identical",
             h["outputs_identical"]),
        ]
    r = fig.get("random", {})
    if "mismatches" in r:
        out.append((f"random traffic: mismatching cycles (seed {r['seed']})",
                    f"{r['mismatches']} of {r['cycles']}", "-", f"{r['mismatch_share']:.2g}", "0",
                    r["goal_met"]))
    s = fig.get("lockstep", {})
    if "python" in s:
        p, c = s["python"], s["c"]
        out += [
            (f"lockstep {s['scenario']}: loop wall time, --ecu c (median of {s['runs']})",
             f"{c['loop_wall_s_median']:.3f} s ({c['sim_s_per_wall_s_median']:.3f} sim s / wall s)",
             f"--ecu python {p['loop_wall_s_median']:.3f} s ({p['sim_s_per_wall_s_median']:.3f})",
             f"python / c {s['python_over_c_loop_wall']:.2f}x", "-", None),
            ("lockstep: voltage frames identical, c and python",
             f"{s['voltage_frames_identical']}", "-", "-", "identical", s["goal_met"]),
        ]
    t = fig.get("target", {})
    if "flash_bytes" in t:
        for what, key, goal in (("flash", "flash", "16 KiB"), ("RAM", "ram", "2 KiB"),
                                ("worst stack", "stack", "512 B")):
            value = t[f"{key}_worst_bytes" if key == "stack" else f"{key}_bytes"]
            out.append((f"target Cortex-M4: {what}", f"{value} B", f"goal {t[f'goal_{key}_bytes']} B",
                        f"{_pct(t[f'{key}_share_of_goal'])} of the goal", f"<= {goal}",
                        value <= t[f"goal_{key}_bytes"]))
        out += [
            ("target on QEMU: instructions per ecu_step, worst (mean)",
             f"{t['instructions_per_ecu_step_max']} ({t['instructions_per_ecu_step_mean']:.0f})",
             f"1 ms at 168 MHz: {t['budget_instructions_per_1_ms']} instructions",
             f"{_pct(t['worst_share_of_1_ms'])} ({_pct(t['mean_share_of_1_ms'])}); "
             "instructions, not cycles", f"<= {_pct(t['goal_worst_share'])}",
             t["worst_share_of_1_ms"] <= t["goal_worst_share"]),
            ("target on QEMU: frames differing from the Python model",
             f"{t['differing_frames']} of {t['frames_compared']}",
             f"{t['cycles_compared']} cycles of {t['logs']} logs", "-", "0", t["differing_frames"] == 0),
        ]
    rt = fig.get("realtime", {})
    if "ecu" in rt:
        e, ct = rt["ecu"], rt["cyclictest"]
        out.append((
            f"realtime --ecu c, {rt['duration_s']:g} s at priority {rt['rt_priority']}: ECU overruns",
            f"{e['overruns']} (jitter p99 {e['jitter_p99_ms']:.3f}, max {e['jitter_max_ms']:.3f} ms; "
            f"release latency max {e['release_latency_max_ms']:.3f} ms; FAULT episodes "
            f"{e['fault_episodes']}; ok {e['ok']})",
            f"cyclictest: {ct['late_wakeups']} of {ct['wakeups']} wake-ups >= {ct['late_threshold_us']} us "
            f"(max {ct['latency_max_us']} us)", "-", "<= cyclictest's", rt["goal_met"]))
    for name in SECTIONS:
        sec = fig.get(name, {})
        if "skipped" in sec:
            out.append((f"{name}: skipped", sec["skipped"], "-", "-", "-", None))
        elif "error" in sec:
            out.append((f"{name}: FAILED", sec["error"], "-", "-", "-", False))
    return out


def _cell(text: str) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def markdown_table(fig: dict) -> str:
    """The figures as a markdown table, under the command and the machine."""
    m = fig.get("machine", {})
    load = fig.get("loadavg_1min")
    load_text = f", load average {load[0]:.2f} before / {load[1]:.2f} after" if load else ""
    lines = [f"Figures by `emb-hil {shlex.join(fig['argv'])}` on {m.get('cpus', '?')} CPUs"
             f"{', ' + m['cpu_model'] if m.get('cpu_model') else ''}, {m.get('system', '?')}, "
             f"Python {m.get('python', '?')}{load_text}.", "",
             "| figure | value | baseline | ratio | goal | met |", "|---|---|---|---|---|---|"]
    for figure, value, baseline, ratio, goal, met in rows(fig):
        mark = "-" if met is None else ("met" if met else "**missed**")
        lines.append(f"| {_cell(figure)} | {_cell(value)} | {_cell(baseline)} | {_cell(ratio)} | "
                     f"{_cell(goal)} | {mark} |")
    return "\n".join(lines) + "\n"
