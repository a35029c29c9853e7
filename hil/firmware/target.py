"""Test vectors through the emulated Cortex-M4, compared frame by frame.

:func:`run_vectors` writes the cycles' rx frames (:mod:`hil.firmware.vectors`), runs
vectors.elf on QEMU (:mod:`hil.firmware.qemu`), counting the instructions of every
``ecu_step`` call at its call site in target_step.c, and reads back the frames the
firmware sent per cycle. :func:`compare` lists every frame that differs from the
expected ones (identifier, DLC and payload, bit for bit), a missing or extra frame
included.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from firmware_model.frames import CanFrame
from hil.firmware import qemu
from hil.firmware.toolchain import Toolchain
from hil.firmware.vectors import VECTORS_IN, VECTORS_OUT, read_outputs, write_vectors

STEP_CALLER = "target_ecu_step"
STEP = "ecu_step"
#: harness exit codes (vector_format.h, startup.h)
EXIT_CODES = {11: "cannot open vectors.in", 12: "cannot open vectors.out",
              13: "bad vector file", 14: "ecu_init failed", 15: "ecu_step sent more than "
              "ECU_MAX_TX_FRAMES frames", 16: "writing vectors.out failed",
              70: "fault exception"}


@dataclass(frozen=True)
class TargetRun:
    """The firmware's frames per cycle, its stack peak and instructions per cycle."""

    tx: list[list[CanFrame]]
    stack_peak_bytes: int
    instructions: list[int]  # per ecu_step call; empty when not counted
    wall_s: float


@dataclass(frozen=True)
class FrameDifference:
    cycle: int
    index: int  # position among the cycle's tx frames
    expected: CanFrame | None
    actual: CanFrame | None

    def describe(self) -> str:
        def show(f: CanFrame | None) -> str:
            return "none" if f is None else f"{f.arbitration_id:#05x} [{len(f.data)}] {f.data.hex(' ')}"
        return f"cycle {self.cycle} frame {self.index}: expected {show(self.expected)}, " \
               f"M4 {show(self.actual)}"


def run_vectors(tc: Toolchain, vectors_elf: Path, cycles: Sequence[Sequence[CanFrame]],
                workdir: Path, *, timeout_s: float, count: bool = True) -> TargetRun:
    """Run ``cycles`` through the firmware on QEMU in ``workdir``; QemuError on failure."""
    workdir.mkdir(parents=True, exist_ok=True)
    write_vectors(workdir / VECTORS_IN, cycles)
    (workdir / VECTORS_OUT).unlink(missing_ok=True)
    sites = [qemu.find_call_site(tc, vectors_elf, STEP_CALLER, STEP)] if count else []
    run = qemu.run(tc, vectors_elf, workdir, timeout_s=timeout_s, sites=sites)
    if run.exit_code != 0:
        what = EXIT_CODES.get(run.exit_code, "unknown exit code")
        raise qemu.QemuError(f"{vectors_elf.name} exited {run.exit_code} ({what})"
                             f"{': ' + run.stdout.strip() if run.stdout.strip() else ''}")
    outputs = read_outputs(workdir / VECTORS_OUT)
    if outputs.step_calls != len(cycles) or len(outputs.tx) != len(cycles):
        raise qemu.QemuError(f"{len(cycles)} cycles fed, the harness ran {outputs.step_calls}")
    instructions = run.instructions.get(STEP, [])
    if count and len(instructions) != len(cycles):
        raise qemu.QemuError(f"{len(instructions)} ecu_step calls counted, {len(cycles)} made")
    return TargetRun(tx=outputs.tx, stack_peak_bytes=outputs.stack_peak_bytes,
                     instructions=instructions, wall_s=run.wall_s)


def compare(expected: Sequence[Sequence[CanFrame]],
            actual: Sequence[Sequence[CanFrame]]) -> list[FrameDifference]:
    """Every frame that is not identical (a missing or extra frame too), cycle by cycle."""
    diffs: list[FrameDifference] = []
    for k in range(max(len(expected), len(actual))):
        want = expected[k] if k < len(expected) else []
        got = actual[k] if k < len(actual) else []
        for i in range(max(len(want), len(got))):
            e = want[i] if i < len(want) else None
            a = got[i] if i < len(got) else None
            if e != a:
                diffs.append(FrameDifference(k, i, e, a))
    return diffs
