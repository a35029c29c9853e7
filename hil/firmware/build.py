"""Cross-compiling the firmware and the QEMU harness for the Cortex-M4.

Every C file is compiled with :data:`CFLAGS` (C99, every warning an error, no float
unit: the firmware has no floating point at all) and ``-fstack-usage
-fcallgraph-info=su``, which leave per object a ``.su`` file (stack frame per function)
and a ``.ci`` file (its call graph with the frames) for :mod:`hil.firmware.stack`.
Three images are linked with ``--gc-sections`` by firmware_model/c/target/an386.ld:

* ``vectors.elf``: the firmware with the test-vector harness (start-up, semihosting,
  vectors_main.c), run by :mod:`hil.firmware.target`;
* ``size.elf``: the firmware alone, entered at ``size_main`` (size_main.c, which calls
  ecu_init and ecu_step), no start-up and no harness: what :mod:`hil.firmware.size`
  measures;
* ``probe.elf``: no firmware; the instruction-count probes of known_loop.S, whose counts
  are known, to prove the counter of :mod:`hil.firmware.qemu`.
"""

from __future__ import annotations

import os
import subprocess
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

from firmware_model.c_build import C_DIR
from firmware_model.errors import InputError
from hil.firmware.toolchain import Toolchain

#: the firmware's C sources: every *.c of this folder (its API in ecu.h)
FIRMWARE_DIR = C_DIR
#: the QEMU harness (not part of the firmware)
TARGET_DIR = FIRMWARE_DIR / "target"
LINKER_SCRIPT = TARGET_DIR / "an386.ld"

CPU_FLAGS = ("-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=soft")
CFLAGS = (*CPU_FLAGS, "-Os", "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic",
          "-Wconversion", "-Wshadow", "-Wvla", "-ffunction-sections", "-fdata-sections",
          "-fstack-usage", "-fcallgraph-info=su")
LDFLAGS = (*CPU_FLAGS, "-nostartfiles", "-Wl,--gc-sections", "-T", str(LINKER_SCRIPT))

HARNESS_SOURCES = ("startup.c", "semihost.c")
VECTORS_SOURCES = (*HARNESS_SOURCES, "target_step.c", "vectors_main.c")
PROBE_SOURCES = (*HARNESS_SOURCES, "probe.c", "known_loop.S", "probe_main.c")
SIZE_SOURCES = ("size_main.c",)
SIZE_ENTRY = "size_main"
COMPILE_TIMEOUT_S = 120.0


class BuildError(RuntimeError):
    """The compiler or the linker failed; the message carries its output."""


@dataclass(frozen=True)
class FirmwareBuild:
    """The images and the stack-analysis files of one build."""

    directory: Path
    vectors_elf: Path
    size_elf: Path
    firmware_sources: tuple[Path, ...]
    firmware_objects: tuple[Path, ...]
    su_files: tuple[Path, ...]  # of the firmware objects only
    ci_files: tuple[Path, ...]


def firmware_sources(firmware_dir: Path = FIRMWARE_DIR) -> tuple[Path, ...]:
    """The firmware's C files; InputError when the folder has no ecu.h and ecu sources."""
    header = firmware_dir / "ecu.h"
    if not header.is_file():
        raise InputError(f"{firmware_dir}: no ecu.h (the firmware's API) in the firmware folder")
    sources = tuple(sorted(firmware_dir.glob("*.c")))
    if not sources:
        raise InputError(f"{firmware_dir}: no C sources")
    return sources


def _run(argv: Sequence[str], what: str) -> None:
    try:
        proc = subprocess.run(list(argv), capture_output=True, text=True,
                              timeout=COMPILE_TIMEOUT_S, stdin=subprocess.DEVNULL)
    except subprocess.TimeoutExpired:
        raise BuildError(f"{what}: no result within {COMPILE_TIMEOUT_S:g} s") from None
    if proc.returncode != 0:
        raise BuildError(f"{what} failed (exit {proc.returncode}):\n"
                         f"{(proc.stderr + proc.stdout).strip()}")


def _compile(tc: Toolchain, sources: Sequence[Path], out_dir: Path, prefix: str,
             includes: Sequence[Path]) -> list[Path]:
    """Objects of ``sources`` in ``out_dir`` (named prefix + stem); .su/.ci beside them."""
    jobs = []
    for src in sources:
        obj = out_dir / f"{prefix}{src.stem}.o"
        flags = CPU_FLAGS if src.suffix == ".S" else CFLAGS
        argv = [tc.gcc, *flags, *(f"-I{d}" for d in includes), "-c", str(src), "-o", str(obj)]
        jobs.append((argv, f"compiling {src}", obj))
    with ThreadPoolExecutor(max_workers=os.cpu_count() or 1) as pool:
        for future in [pool.submit(_run, argv, what) for argv, what, _obj in jobs]:
            future.result()
    return [obj for _argv, _what, obj in jobs]


def _link(tc: Toolchain, objects: Sequence[Path], elf: Path, extra: Sequence[str] = ()) -> Path:
    _run([tc.gcc, *LDFLAGS, *extra, *map(str, objects), "-o", str(elf),
          f"-Wl,-Map={elf.with_suffix('.map')}"], f"linking {elf.name}")
    return elf


def build_firmware(tc: Toolchain, out_dir: Path, firmware_dir: Path = FIRMWARE_DIR) -> FirmwareBuild:
    """Compile the firmware and the harness into ``out_dir``; link vectors.elf and size.elf."""
    sources = firmware_sources(firmware_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    includes = (firmware_dir, TARGET_DIR)
    firmware = _compile(tc, sources, out_dir, "fw_", includes)
    harness = _compile(tc, [TARGET_DIR / s for s in VECTORS_SOURCES], out_dir, "tg_", includes)
    size_main = _compile(tc, [TARGET_DIR / s for s in SIZE_SOURCES], out_dir, "sz_", includes)
    vectors = _link(tc, [*harness, *firmware], out_dir / "vectors.elf")
    size = _link(tc, [*size_main, *firmware], out_dir / "size.elf", ("-e", SIZE_ENTRY))
    return FirmwareBuild(
        directory=out_dir, vectors_elf=vectors, size_elf=size, firmware_sources=sources,
        firmware_objects=tuple(firmware),
        su_files=tuple(o.with_suffix(".su") for o in firmware),
        ci_files=tuple(o.with_suffix(".ci") for o in firmware),
    )


def build_probe(tc: Toolchain, out_dir: Path) -> Path:
    """probe.elf (no firmware) in ``out_dir``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    objects = _compile(tc, [TARGET_DIR / s for s in PROBE_SOURCES], out_dir, "pr_", (TARGET_DIR,))
    return _link(tc, objects, out_dir / "probe.elf")
