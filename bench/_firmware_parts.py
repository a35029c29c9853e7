"""`emb-hil bench firmware`: the random, lockstep, target and realtime parts.

Each function returns its section of the JSON; a part that cannot run raises
:class:`PartFailed` (one line). The child commands are `emb-hil` (the console script
beside this interpreter, bench.startup.emb_hil_argv) and cyclictest (rt-tests).
"""

from __future__ import annotations

import json
import re
import shutil
import statistics
import subprocess
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from bench.startup import emb_hil_argv

LOCKSTEP_SCENARIO = "paper-fig7"
LOCKSTEP_TIMEOUT_S = 600.0
TARGET_TIMEOUT_S = 1800.0
#: target goals (the firmware's own, hil/firmware/size.py, and the worst ecu_step)
GOAL_FLASH_BYTES = 16 * 1024
GOAL_RAM_BYTES = 2 * 1024
GOAL_STACK_BYTES = 512
GOAL_WORST_SHARE = 0.05
#: realtime: a wake-up this late (us) leaves less than 0.1 ms of a 1 ms period
LATE_WAKEUP_US = 900
CYCLICTEST_INTERVAL_US = 1000
CYCLICTEST_HISTOGRAM_US = 2000

Log = Callable[[str], None]


class PartFailed(RuntimeError):
    """A part could not be measured (the message is one line)."""


def _last_line(text: str) -> str:
    return (text.strip().splitlines() or ["(no error output)"])[-1]


def _run(argv: list[str], timeout_s: float) -> subprocess.CompletedProcess:
    try:
        return subprocess.run(argv, check=False, stdin=subprocess.DEVNULL, capture_output=True, text=True,
                              timeout=timeout_s)
    except subprocess.TimeoutExpired:
        raise PartFailed(f"`{' '.join(Path(argv[0]).name if i == 0 else a for i, a in enumerate(argv))}` "
                         f"still running after {timeout_s:.0f} s, stopped") from None
    except OSError as err:
        raise PartFailed(f"cannot start {argv[0]}: {err}") from None


def _json_of(argv: list[str], path: Path, timeout_s: float, ok_codes: tuple[int, ...] = (0,)) -> dict:
    """Run an `emb-hil` command that writes ``path`` (--json); its JSON."""
    done = _run(argv, timeout_s)
    shown = "emb-hil " + " ".join(argv[len(emb_hil_argv()):])
    if done.returncode not in ok_codes or not path.is_file():
        raise PartFailed(f"`{shown}` exited with {done.returncode}: {_last_line(done.stderr)}")
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as err:
        raise PartFailed(f"`{shown}`: unreadable --json output ({err})") from None


# ---------------------------------------------------------------------------------------
# random


def random_figures(cycles: int, seed: int, log: Log) -> dict:
    """Both ECUs on ``cycles`` cycles of seeded random receive traffic."""
    from firmware_model.ecu_c_check import compare_random

    log(f"bench firmware: random: {cycles} cycles of seeded random traffic through both ECUs "
        "(outputs and state compared every cycle) ...")
    t0 = time.perf_counter()
    mismatches = compare_random(cycles, seed)
    wall_s = time.perf_counter() - t0
    return {"cycles": cycles, "seed": seed, "mismatches": mismatches,
            "mismatch_share": mismatches / cycles, "wall_s": wall_s,
            "us_per_cycle": wall_s / cycles * 1e6, "goal_mismatches": 0,
            "goal_met": mismatches == 0}


# ---------------------------------------------------------------------------------------
# lockstep


def lockstep_figures(runs: int, log: Log) -> dict:
    """`emb-hil run --ecu python` and `--ecu c`, interleaved, ``runs`` times each."""
    impls = ("python", "c")
    out: dict = {"scenario": LOCKSTEP_SCENARIO, "runs": runs}
    walls: dict[str, list[float]] = {i: [] for i in impls}
    rates: dict[str, list[float]] = {i: [] for i in impls}
    hashes: dict[str, set[str]] = {i: set() for i in impls}
    with tempfile.TemporaryDirectory(prefix="emb-hil-bench-firmware-") as tmp:
        for r in range(runs):
            for impl in impls:
                log(f"bench firmware: lockstep [{r + 1}/{runs}] emb-hil run --scenario "
                    f"{LOCKSTEP_SCENARIO} --ecu {impl} ...")
                path = Path(tmp) / f"{impl}{r}.json"
                summary = _json_of([*emb_hil_argv(), "run", "--scenario", LOCKSTEP_SCENARIO,
                                    "--ecu", impl, "--quiet", "--json", str(path)],
                                   path, LOCKSTEP_TIMEOUT_S)
                if not summary.get("ok") or summary.get("ecu_impl") != impl:
                    raise PartFailed(f"emb-hil run --ecu {impl}: not ok ({summary.get('error')})")
                walls[impl].append(summary["loop_wall_s"])
                rates[impl].append(summary["sim_s_per_wall_s"])
                hashes[impl].add(summary["voltage_frames_sha256"])
    for impl in impls:
        out[impl] = {"loop_wall_s_median": statistics.median(walls[impl]),
                     "sim_s_per_wall_s_median": statistics.median(rates[impl]),
                     "loop_walls_s": walls[impl], "sim_s_per_wall_s": rates[impl]}
    out["python_over_c_loop_wall"] = (out["python"]["loop_wall_s_median"]
                                      / out["c"]["loop_wall_s_median"])
    out["c_over_python_sim_s_per_wall_s"] = (out["c"]["sim_s_per_wall_s_median"]
                                             / out["python"]["sim_s_per_wall_s_median"])
    every = hashes["python"] | hashes["c"]
    out["voltage_frames_sha256"] = {i: sorted(h) for i, h in hashes.items()}
    out["voltage_frames_identical"] = len(every) == 1
    out["goal_met"] = out["voltage_frames_identical"]
    return out


# ---------------------------------------------------------------------------------------
# target


def target_figures(log: Log) -> dict:
    """`emb-hil firmware size` and `check` (Cortex-M4, QEMU); ``skipped`` without the
    cross toolchain or the emulator."""
    from hil.commands.firmware import BUDGET_INSTRUCTIONS, CPU_CLOCK_HZ
    from hil.firmware.toolchain import missing

    problem = missing()
    if problem is not None:
        return {"skipped": problem}
    with tempfile.TemporaryDirectory(prefix="emb-hil-bench-firmware-") as tmp:
        log("bench firmware: target: emb-hil firmware size (Cortex-M4 build) ...")
        size_path = Path(tmp) / "size.json"
        # exit 1: built, outside a goal (judged here); the JSON is written either way
        size = _json_of([*emb_hil_argv(), "firmware", "size", "--json", str(size_path)],
                        size_path, TARGET_TIMEOUT_S, ok_codes=(0, 1))
        log("bench firmware: target: emb-hil firmware check (the reference logs on QEMU, "
            "instructions counted; about half a minute) ...")
        check_path = Path(tmp) / "check.json"
        check = _json_of([*emb_hil_argv(), "firmware", "check", "--json", str(check_path)],
                         check_path, TARGET_TIMEOUT_S, ok_codes=(0, 1))
    t = check["totals"]
    worst = t["instructions_per_cycle_max"]
    share = worst / BUDGET_INSTRUCTIONS
    out = {
        "flash_bytes": size["flash_bytes"], "ram_bytes": size["ram_bytes"],
        "stack_worst_bytes": size["stack_worst_bytes"],
        "goal_flash_bytes": GOAL_FLASH_BYTES, "goal_ram_bytes": GOAL_RAM_BYTES,
        "goal_stack_bytes": GOAL_STACK_BYTES,
        "flash_share_of_goal": size["flash_bytes"] / GOAL_FLASH_BYTES,
        "ram_share_of_goal": size["ram_bytes"] / GOAL_RAM_BYTES,
        "stack_share_of_goal": size["stack_worst_bytes"] / GOAL_STACK_BYTES,
        "logs": t["logs"], "cycles_compared": t["cycles"], "frames_compared": t["frames_compared"],
        "differing_frames": t["differing_frames"],
        "instructions_per_ecu_step_max": worst,
        "instructions_per_ecu_step_mean": t["instructions_per_cycle_mean"],
        "cpu_clock_hz": CPU_CLOCK_HZ, "budget_instructions_per_1_ms": BUDGET_INSTRUCTIONS,
        "worst_share_of_1_ms": share,
        "mean_share_of_1_ms": t["instructions_per_cycle_mean"] / BUDGET_INSTRUCTIONS,
        "share_note": "instructions / 168000 (1 ms at 168 MHz at one instruction per "
                      "clock): instructions, not clock cycles",
        "goal_worst_share": GOAL_WORST_SHARE,
        "counter_exact": bool(check.get("counter_proof", {}).get("exact")),
        "size_ok": bool(size.get("ok")), "check_ok": bool(check.get("ok")),
    }
    out["goal_met"] = (out["flash_bytes"] <= GOAL_FLASH_BYTES and out["ram_bytes"] <= GOAL_RAM_BYTES
                       and out["stack_worst_bytes"] <= GOAL_STACK_BYTES
                       and share <= GOAL_WORST_SHARE and out["differing_frames"] == 0)
    return out


# ---------------------------------------------------------------------------------------
# realtime


def parse_cyclictest(text: str) -> dict:
    """Figures of `cyclictest -q -h US` output of one thread (latencies in us)."""
    buckets: dict[int, int] = {}
    fields: dict[str, int] = {}
    for line in text.splitlines():
        m = re.fullmatch(r"(\d+)\s+(\d+)", line.strip())
        if m:
            buckets[int(m.group(1))] = int(m.group(2))
            continue
        m = re.fullmatch(r"#\s*(Total|Min Latencies|Avg Latencies|Max Latencies|"
                         r"Histogram Overflows):\s*(\d+)", line.strip())
        if m:
            fields[m.group(1)] = int(m.group(2))
    need = ("Total", "Max Latencies", "Histogram Overflows")
    if not buckets or any(k not in fields for k in need):
        raise PartFailed("cyclictest: no histogram summary in its output "
                         f"(missing {', '.join(k for k in need if k not in fields) or 'buckets'})")
    late = sum(n for us, n in buckets.items() if us >= LATE_WAKEUP_US)
    overflows = fields["Histogram Overflows"]
    # cyclictest's Total counts the wake-ups inside the histogram, not the overflows
    return {"wakeups": fields["Total"] + overflows, "wakeups_in_histogram": fields["Total"],
            "latency_min_us": fields.get("Min Latencies"),
            "latency_avg_us": fields.get("Avg Latencies"),
            "latency_max_us": fields["Max Latencies"],
            "histogram_overflows": overflows, "late_wakeups_in_histogram": late,
            "late_threshold_us": LATE_WAKEUP_US, "late_wakeups": late + overflows}


def realtime_figures(duration_s: float, priority: int, log: Log) -> dict:
    """cyclictest at ``priority`` for ``duration_s`` s of 1 ms wake-ups, then the C ECU
    in `emb-hil run --mode realtime` as long; ``skipped`` without cyclictest."""
    exe = shutil.which("cyclictest")
    if exe is None:
        return {"skipped": "cyclictest not found on PATH (install rt-tests)"}
    loops = round(duration_s * 1e6 / CYCLICTEST_INTERVAL_US)
    argv = [exe, "-m", "-q", "-p", str(priority), "-i", str(CYCLICTEST_INTERVAL_US),
            "-l", str(loops), "-h", str(CYCLICTEST_HISTOGRAM_US)]
    log(f"bench firmware: realtime: cyclictest -p {priority} -i {CYCLICTEST_INTERVAL_US}, "
        f"{loops} wake-ups ({duration_s:g} s) ...")
    done = _run(argv, duration_s * 2 + 60)
    if done.returncode != 0:
        raise PartFailed(f"cyclictest exited with {done.returncode}: {_last_line(done.stderr)}")
    ct = parse_cyclictest(done.stdout)
    ct["argv"] = ["cyclictest", *argv[1:]]
    log(f"bench firmware: realtime: emb-hil run --mode realtime --ecu c, {duration_s:g} s ...")
    with tempfile.TemporaryDirectory(prefix="emb-hil-bench-firmware-") as tmp:
        path = Path(tmp) / "realtime.json"
        # exit 1 with a summary: the run ended early (a node died, a stall): reported, not ok
        summary = _json_of([*emb_hil_argv(), "run", "--mode", "realtime", "--ecu", "c",
                            "--scenario", LOCKSTEP_SCENARIO, "--duration", repr(duration_s),
                            "--rt-priority", str(priority), "--quiet", "--json", str(path)],
                           path, duration_s * 3 + 120, ok_codes=(0, 1))
    ecu = summary.get("timing", {}).get("ecu") or {}
    if not ecu:
        raise PartFailed("emb-hil run --mode realtime: no ECU timing in its summary "
                         f"({summary.get('error')})")
    late = ct["late_wakeups"]
    run = {
        "ok": bool(summary.get("ok")), "error": summary.get("error"),
        "cycles": ecu.get("cycles"), "overruns": ecu["overruns"],
        "jitter_p99_ms": ecu["jitter_p99_ms"], "jitter_max_ms": ecu["jitter_max_ms"],
        "release_latency_max_ms": ecu["latency_max_ms"],
        "fault_episodes": sum(1 for s in summary.get("ecu_state_history", [])
                              if s.get("state") == "FAULT"),
        "scheduler": summary.get("nodes", {}).get("ecu", {}).get("scheduler"),
    }
    return {"duration_s": duration_s, "rt_priority": priority, "cyclictest": ct, "ecu": run,
            "goal": f"ECU overruns <= cyclictest wake-ups >= {LATE_WAKEUP_US} us",
            "goal_met": run["ok"] and run["overruns"] <= late}
