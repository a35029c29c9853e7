"""Proof of the instruction counter (:mod:`hil.firmware.qemu`) on code of known count.

probe.elf (firmware_model/c/target/probe_main.c) calls, for each n of its table,
``target_known_loop(n)`` (7 n + 3 instructions: an IT block with a failing conditional
instruction in its loop) and ``target_known_nested(n)`` (14 n + 13: two nested calls of
the loop), both hand-written Thumb-2 (known_loop.S), through the call sites of probe.c,
and writes n and the results. The proof holds when every counted call equals its
formula, the calls come in the table's order and the results are n and 2 n (the
probes ran as written).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from pathlib import Path

from hil.firmware import qemu
from hil.firmware.build import build_probe
from hil.firmware.toolchain import Toolchain
from hil.firmware.vectors import VECTORS_OUT

PROBE_TIMEOUT_S = 60.0


def loop_instructions(n: int) -> int:
    return 7 * n + 3


def nested_instructions(n: int) -> int:
    return 14 * n + 13


@dataclass(frozen=True)
class CounterProof:
    """Counted and expected instructions per probe call."""

    n: tuple[int, ...]
    loop_counted: tuple[int, ...]
    nested_counted: tuple[int, ...]
    results_ok: bool
    wall_s: float

    @property
    def loop_expected(self) -> tuple[int, ...]:
        return tuple(loop_instructions(n) for n in self.n)

    @property
    def nested_expected(self) -> tuple[int, ...]:
        return tuple(nested_instructions(n) for n in self.n)

    @property
    def exact(self) -> bool:
        return (self.results_ok and self.loop_counted == self.loop_expected
                and self.nested_counted == self.nested_expected)

    def summary(self) -> str:
        pairs = ", ".join(f"n={n}: {c}/{e}" for n, c, e in
                          zip(self.n, self.loop_counted, self.loop_expected, strict=True))
        return (f"instruction counter {'exact' if self.exact else 'WRONG'} on the known loop "
                f"(counted/expected {pairs}; nested calls "
                f"{'exact' if self.nested_counted == self.nested_expected else 'WRONG'})")


def prove(tc: Toolchain, workdir: Path) -> CounterProof:
    """Build and run probe.elf in ``workdir`` and compare the counts with the formulas."""
    elf = build_probe(tc, workdir / "probe")
    sites = [qemu.find_call_site(tc, elf, "target_probe_loop", "target_known_loop"),
             qemu.find_call_site(tc, elf, "target_probe_nested", "target_known_nested")]
    run = qemu.run(tc, elf, workdir, timeout_s=PROBE_TIMEOUT_S, sites=sites)
    if run.exit_code != 0:
        raise qemu.QemuError(f"probe.elf exited {run.exit_code}: {run.stdout.strip()} "
                             f"{run.stderr.strip()}")
    data = (workdir / VECTORS_OUT).read_bytes()
    magic, count = struct.unpack_from("<4sI", data)
    if magic != b"EMBP" or len(data) != 8 + 12 * count:
        raise qemu.QemuError(f"probe output: {len(data)} bytes, header {magic!r}")
    rows = [struct.unpack_from("<3I", data, 8 + 12 * i) for i in range(count)]
    n = tuple(r[0] for r in rows)
    return CounterProof(
        n=n,
        loop_counted=tuple(run.instructions["target_known_loop"]),
        nested_counted=tuple(run.instructions["target_known_nested"]),
        results_ok=all(r[1] == r[0] and r[2] == 2 * r[0] for r in rows),
        wall_s=run.wall_s,
    )
