"""`emb-hil firmware size|check`: the C firmware on a Cortex-M4 (QEMU mps2-an386)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

NAME = "firmware"
HELP = "the C firmware cross-built for the Cortex-M4: size, stack, and bit-exact on QEMU"
DESCRIPTION = """\
size:   cross-compile firmware_model/c/ (arm-none-eabi-gcc -mcpu=cortex-m4 -mthumb -Os,
        C99, every warning an error) and report the image of the firmware alone
        (size_main.c calling ecu_init and ecu_step, --gc-sections): flash (.text,
        .rodata and the .data initial values), RAM (.data + .bss) and the worst-case
        stack per call path (GCC's .su and .ci files, library code from the
        disassembly), next to the goals: flash <= 16 KiB, RAM <= 2 KiB, stack <= 512 B.
        Also lists the library calls and refuses heap and floating point. Exit 0 within
        the goals, 1 otherwise.
check:  run CAN logs (default: every reference log of can/logs) through the firmware
        on the emulated Cortex-M4 (qemu-system-arm -M mps2-an386): per task cycle the
        frames the Python replay feeds the ECU go in, and every frame the firmware sends
        is compared bit for bit with what the Python model (firmware_model.ecu) sends;
        --random CYCLES adds seeded random faulty receive traffic as one more set.
        Prints per log the cycles, the differing frames, and the instructions per
        ecu_step call (max, mean), exact: counted from QEMU's one-line-per-instruction
        execution log, the counter first proven on a loop of known count. The share of
        the 1 ms budget is instructions / 168 000 (168 MHz); instructions are not
        cycles (loads, taken branches and divisions take more; flash wait states come
        on top). Exit 0 when no frame differs, 1 otherwise.

Missing arm-none-eabi-gcc or qemu-system-arm: one line naming it, exit 2."""

CPU_CLOCK_HZ = 168_000_000
TASK_PERIOD_S = 1e-3
BUDGET_INSTRUCTIONS = int(CPU_CLOCK_HZ * TASK_PERIOD_S)  # instructions at 1 per clock
DEFAULT_TIMEOUT_S = 600.0
MAX_TIMEOUT_S = 3600.0
SHOWN_DIFFERENCES = 5
STACK_TOP = 8
STACK_ROOTS = ("ecu_step", "ecu_init")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from hil.outputs import number

    sub = parser.add_subparsers(dest="verb", metavar="{size,check}")
    sub.required = True
    size = sub.add_parser("size", help="flash, RAM and worst stack against the goals",
                          description=DESCRIPTION,
                          formatter_class=argparse.RawDescriptionHelpFormatter)
    size.add_argument("--json", type=Path, metavar="PATH", help="also write the figures as JSON")
    size.add_argument("--firmware-dir", type=Path, default=None, metavar="DIR",
                      help="the firmware's C sources (default firmware_model/c)")
    size.set_defaults(handler=_size)
    check = sub.add_parser("check", help="logs through the firmware on QEMU, bit-exact against "
                           "the Python model", description=DESCRIPTION,
                           formatter_class=argparse.RawDescriptionHelpFormatter)
    check.add_argument("logs", nargs="*", type=Path, metavar="LOG",
                       help="CAN logs (default: the reference logs of can/logs)")
    check.add_argument("--cycle-rule", choices=("sequence", "time", "aligned"), default=None,
                       help="how logged inputs make task cycles (default: the manifest's rule "
                       "for a reference log, else sequence)")
    check.add_argument("--random", **number(0, 1_000_000, integer=True), default=0,
                       metavar="CYCLES",
                       help="also run about CYCLES cycles of seeded random receive traffic "
                       "(lost, corrupt, repeated, late, babbling and out-of-range frames, "
                       "timeouts: firmware_model.ecu_c_check) as one more vector set")
    check.add_argument("--seed", **number(0, 2**32 - 1, integer=True), default=0,
                       help="seed of --random (default 0)")
    check.add_argument("--json", type=Path, metavar="PATH", help="also write the results as JSON")
    check.add_argument("--no-count", action="store_true",
                       help="compare frames only, without the instruction count (faster)")
    check.add_argument("--timeout", **number(0.0, MAX_TIMEOUT_S, lo_open=True, unit="s"),
                       default=DEFAULT_TIMEOUT_S, metavar="S",
                       help=f"limit of one QEMU run (default {DEFAULT_TIMEOUT_S:g} s)")
    check.add_argument("--firmware-dir", type=Path, default=None, metavar="DIR",
                       help="the firmware's C sources (default firmware_model/c)")
    check.set_defaults(handler=_check)


def run(args: argparse.Namespace) -> int:  # pragma: no cover - subparser handlers run
    return int(args.handler(args))


def _firmware_dir(args: argparse.Namespace) -> Path:
    from firmware_model.errors import InputError
    from hil.firmware.build import FIRMWARE_DIR

    folder = args.firmware_dir if args.firmware_dir is not None else FIRMWARE_DIR
    if not folder.is_dir():
        raise InputError(f"--firmware-dir {folder}: not a directory")
    if not (folder / "ecu.h").is_file():
        raise InputError(f"--firmware-dir {folder}: no ecu.h (the firmware's API)")
    return folder


def _fail(line: str) -> int:
    print(f"emb-hil: error: {line}", file=sys.stderr)
    return 1


def _build(tc: Any, workdir: Path, folder: Path) -> Any:
    from hil.firmware.build import build_firmware

    return build_firmware(tc, workdir / "build", folder)


# -- size ---------------------------------------------------------------------------


def size_figures(tc: Any, build: Any) -> dict[str, Any]:
    """Flash, RAM, stack and library calls of a build, with the goals (the JSON)."""
    from hil.firmware import disassembly, size, stack
    from hil.firmware.build import CFLAGS

    sizes = size.measure(tc, build.size_elf)
    image = disassembly.functions(tc, build.size_elf)
    taken = disassembly.address_taken(tc, list(build.firmware_objects))
    stacks = stack.analyse(build.ci_files, build.su_files, image, taken)
    calls = size.library_calls(tc, build.firmware_objects)
    bad = size.forbidden(calls)
    roots = {r: stacks.worst(r) for r in STACK_ROOTS if r in stacks.functions}
    worst = max((f.worst_bytes for f in roots.values()), default=0)

    def entry(f: Any) -> dict[str, Any]:
        return {"function": stack.short_name(f.name), "frame_bytes": f.frame_bytes,
                "worst_bytes": f.worst_bytes, "where": f.where,
                "path": [stack.short_name(p) for p in f.path]}

    ok = (sizes.flash_bytes <= size.FLASH_GOAL_BYTES and sizes.ram_bytes <= size.RAM_GOAL_BYTES
          and worst <= size.STACK_GOAL_BYTES and not stacks.unbounded and not bad
          and set(roots) == set(STACK_ROOTS))
    return {
        "image": f"{build.size_elf.name}: the firmware ({len(build.firmware_sources)} C files) "
                 "+ size_main.c, --gc-sections",
        "cflags": list(CFLAGS),
        "flash_bytes": sizes.flash_bytes, "flash_goal_bytes": size.FLASH_GOAL_BYTES,
        "flash_sections": sizes.flash_sections,
        "ram_bytes": sizes.ram_bytes, "ram_goal_bytes": size.RAM_GOAL_BYTES,
        "ram_sections": sizes.ram_sections,
        "stack_worst_bytes": worst, "stack_goal_bytes": size.STACK_GOAL_BYTES,
        "stack_roots": {r: entry(f) for r, f in roots.items()},
        "stack_top": [entry(f) for f in stacks.top(STACK_TOP)],
        "stack_unbounded": stacks.unbounded,
        "indirect_call_targets": [stack.short_name(t) for t in stacks.indirect_targets],
        "library_calls": calls, "forbidden_calls": bad,
        "largest_symbols": [{"symbol": n, "bytes": b, "region": r}
                            for n, b, r in sizes.largest_symbols],
        "ok": ok,
    }


def _goal(value: int, goal: int) -> str:
    return f"goal <= {goal} B: {'OK' if value <= goal else 'OVER'} ({100 * value / goal:.0f} %)"


def format_size(fig: dict[str, Any]) -> str:
    def parts(sections: dict[str, int]) -> str:
        return ", ".join(f"{name} {n}" for name, n in sections.items())

    lines = [f"Cortex-M4 image {fig['image']}",
             f"flash {fig['flash_bytes']:>6} B ({parts(fig['flash_sections'])})  "
             f"{_goal(fig['flash_bytes'], fig['flash_goal_bytes'])}",
             f"RAM   {fig['ram_bytes']:>6} B ({parts(fig['ram_sections'])})  "
             f"{_goal(fig['ram_bytes'], fig['ram_goal_bytes'])}",
             f"stack {fig['stack_worst_bytes']:>6} B worst case, " + "; ".join(
                 f"{r}: {e['worst_bytes']} B" for r, e in fig["stack_roots"].items())
             + f"  {_goal(fig['stack_worst_bytes'], fig['stack_goal_bytes'])}",
             "worst stack per function (frame, worst through it, path):"]
    for e in fig["stack_top"]:
        lines.append(f"  {e['function']:<36} {e['frame_bytes']:>4} B {e['worst_bytes']:>5} B  "
                     f"{' > '.join(e['path'])}")
    if fig["indirect_call_targets"]:
        lines.append("indirect calls bounded by the address-taken functions: "
                     + ", ".join(fig["indirect_call_targets"]))
    if fig["stack_unbounded"]:
        lines.append("stack NOT bounded: " + "; ".join(fig["stack_unbounded"]))
    lines.append("library calls: " + (", ".join(fig["library_calls"]) or "none")
                 + "; heap or floating point: " + (", ".join(fig["forbidden_calls"]) or "none"))
    lines.append("largest symbols: " + ", ".join(
        f"{s['symbol']} {s['bytes']} B ({s['region']})" for s in fig["largest_symbols"]))
    return "\n".join(lines)


def _size(args: argparse.Namespace) -> int:
    import tempfile

    from hil.firmware import toolchain
    from hil.firmware.build import BuildError
    from hil.outputs import OutputWriter, PathCheck

    PathCheck().output("--json", args.json).check()
    folder = _firmware_dir(args)
    tc = toolchain.find(emulator=False)
    with tempfile.TemporaryDirectory(prefix="emb-hil-firmware-") as tmp:
        try:
            build = _build(tc, Path(tmp), folder)
        except BuildError as err:
            return _fail(f"firmware build: {err}")
        fig = size_figures(tc, build)
    print(format_size(fig))
    outputs = OutputWriter()
    outputs.text("--json", args.json, json.dumps(fig, indent=1) + "\n")
    return outputs.report() or (0 if fig["ok"] else 1)


# -- check --------------------------------------------------------------------------


def check_log(tc: Any, build: Any, vectors: Any, workdir: Path, *, timeout_s: float,
              count: bool) -> dict[str, Any]:
    """One log's vectors on the M4, compared with the model (the JSON of one log)."""
    from hil.firmware.target import compare, run_vectors

    result = run_vectors(tc, build.vectors_elf, vectors.rx, workdir, timeout_s=timeout_s,
                         count=count)
    diffs = compare(vectors.expected_tx, result.tx)
    compared = sum(max(len(e), len(a)) for e, a in zip(vectors.expected_tx, result.tx, strict=True))
    row: dict[str, Any] = {
        "log": str(vectors.log), "cycle_rule": vectors.cycle_rule, "cycles": len(vectors.rx),
        "rx_frames": sum(map(len, vectors.rx)), "frames_compared": compared,
        "differing_frames": len(diffs),
        "first_differences": [d.describe() for d in diffs[:SHOWN_DIFFERENCES]],
        "stack_peak_measured_bytes": result.stack_peak_bytes, "qemu_s": round(result.wall_s, 3),
    }
    if result.instructions:
        insns = result.instructions
        row.update({
            "instructions_per_cycle_max": max(insns),
            "instructions_per_cycle_mean": round(sum(insns) / len(insns), 1),
            "instructions_per_cycle_min": min(insns),
            "budget_instructions": BUDGET_INSTRUCTIONS,
            "budget_share_max": round(max(insns) / BUDGET_INSTRUCTIONS, 6),
            "budget_share_mean": round(sum(insns) / len(insns) / BUDGET_INSTRUCTIONS, 6),
        })
    return row


def _format_row(row: dict[str, Any]) -> str:
    text = (f"{Path(row['log']).name} ({row['cycle_rule']}): {row['cycles']} cycles, "
            f"{row['frames_compared']} frames compared, {row['differing_frames']} differing")
    if "instructions_per_cycle_max" in row:
        text += (f"; instructions per cycle max {row['instructions_per_cycle_max']}, mean "
                 f"{row['instructions_per_cycle_mean']:.1f} "
                 f"({100 * row['budget_share_max']:.2f} % / "
                 f"{100 * row['budget_share_mean']:.2f} % of {BUDGET_INSTRUCTIONS} per 1 ms)")
    text += f"; stack peak {row['stack_peak_measured_bytes']} B; QEMU {row['qemu_s']:.1f} s"
    return text + "".join(f"\n    {d}" for d in row["first_differences"])


def _check(args: argparse.Namespace) -> int:
    import tempfile
    import time

    from hil.commands._firmware_vectors import log_vectors, random_vectors
    from hil.firmware import counter_proof, toolchain
    from hil.firmware.build import BuildError
    from hil.firmware.qemu import QemuError
    from hil.firmware.vectors import VectorFormatError
    from hil.outputs import OutputWriter, PathCheck, check_number
    from hil.replay.reference_logs import reference_logs

    logs = list(args.logs) or [path for _entry, path in reference_logs()]
    check_number("--random", args.random, 0, 1_000_000)
    paths = PathCheck()
    for log in logs:
        paths.input("LOG", log)
    paths.output("--json", args.json).check()
    check_number("--timeout", args.timeout, 0.0, MAX_TIMEOUT_S, lo_open=True, unit="s")
    folder = _firmware_dir(args)
    tc = toolchain.find()
    vectors = [log_vectors(log, args.cycle_rule) for log in logs]  # bad logs: before the work
    if args.random:
        vectors.append(random_vectors(args.random, args.seed))
    start = time.perf_counter()
    report: dict[str, Any] = {"logs": []}
    with tempfile.TemporaryDirectory(prefix="emb-hil-firmware-") as tmp:
        try:
            build = _build(tc, Path(tmp), folder)
            if not args.no_count:
                proof = counter_proof.prove(tc, Path(tmp) / "proof")
                print(proof.summary(), flush=True)
                report["counter_proof"] = {"exact": proof.exact, "n": proof.n,
                                           "loop_counted": proof.loop_counted,
                                           "loop_expected": proof.loop_expected,
                                           "nested_counted": proof.nested_counted,
                                           "nested_expected": proof.nested_expected}
                if not proof.exact:
                    return _fail("the instruction counter is not exact on the known loop")
            for k, v in enumerate(vectors):
                row = check_log(tc, build, v, Path(tmp) / f"log{k}", timeout_s=args.timeout,
                                count=not args.no_count)
                report["logs"].append(row)
                print(_format_row(row), flush=True)
        except BuildError as err:
            return _fail(f"firmware build: {err}")
        except (QemuError, VectorFormatError) as err:
            return _fail(f"QEMU run: {err}")
    rows = report["logs"]
    differing = sum(r["differing_frames"] for r in rows)
    report["totals"] = {"logs": len(rows), "cycles": sum(r["cycles"] for r in rows),
                        "frames_compared": sum(r["frames_compared"] for r in rows),
                        "differing_frames": differing, "wall_s": round(time.perf_counter() - start, 1)}
    if not args.no_count:
        report["totals"]["instructions_per_cycle_max"] = max(r["instructions_per_cycle_max"] for r in rows)
        cycles = report["totals"]["cycles"]
        report["totals"]["instructions_per_cycle_mean"] = round(
            sum(r["instructions_per_cycle_mean"] * r["cycles"] for r in rows) / cycles, 1)
    report["ok"] = differing == 0
    t = report["totals"]
    line = (f"total: {t['logs']} logs, {t['cycles']} cycles, {t['frames_compared']} frames "
            f"compared, {t['differing_frames']} differing")
    if "instructions_per_cycle_max" in t:
        t["cycles_per_instruction_headroom"] = round(
            BUDGET_INSTRUCTIONS / t["instructions_per_cycle_max"], 1)
        line += (f"; instructions per cycle max {t['instructions_per_cycle_max']} "
                 f"({100 * t['instructions_per_cycle_max'] / BUDGET_INSTRUCTIONS:.2f} % of "
                 f"{BUDGET_INSTRUCTIONS}), mean {t['instructions_per_cycle_mean']:.1f}; the 1 ms "
                 f"budget at 168 MHz holds up to {t['cycles_per_instruction_headroom']:g} clock "
                 "cycles per instruction on average")
    print(line + f"; {t['wall_s']:.1f} s")
    outputs = OutputWriter()
    outputs.text("--json", args.json, json.dumps(report, indent=1) + "\n")
    return outputs.report() or (0 if report["ok"] else 1)
