"""The cross toolchain and the emulator: found on PATH, or one line saying what is missing.

arm-none-eabi-gcc (with newlib: Debian gcc-arm-none-eabi and libnewlib-arm-none-eabi),
its binutils (nm, objdump) and qemu-system-arm (QEMU >= 7.2 for mps2-an386's Cortex-M4
with semihosting).
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass

from firmware_model.errors import InputError

#: tool -> the package that provides it (Debian), for the one-line message
TOOLS: dict[str, str] = {
    "arm-none-eabi-gcc": "gcc-arm-none-eabi and libnewlib-arm-none-eabi",
    "arm-none-eabi-nm": "binutils-arm-none-eabi",
    "arm-none-eabi-objdump": "binutils-arm-none-eabi",
    "qemu-system-arm": "qemu-system-arm",
}
COMPILER_TOOLS = ("arm-none-eabi-gcc", "arm-none-eabi-nm", "arm-none-eabi-objdump")
EMULATOR_TOOLS = ("qemu-system-arm",)


class ToolchainMissing(InputError):
    """A tool the command needs is not on PATH (the message names it and its package)."""


@dataclass(frozen=True)
class Toolchain:
    """Absolute paths of the tools."""

    gcc: str
    nm: str
    objdump: str
    qemu: str | None  # None when only building was asked for


def missing(tools: tuple[str, ...] = (*COMPILER_TOOLS, *EMULATOR_TOOLS)) -> str | None:
    """One line naming the tools of ``tools`` not on PATH and their packages, or None."""
    absent = [t for t in tools if shutil.which(t) is None]
    if not absent:
        return None
    packages = sorted({TOOLS[t] for t in absent})
    return f"{', '.join(absent)} not found on PATH (install {'; '.join(packages)})"


def find(*, emulator: bool = True) -> Toolchain:
    """The tools on PATH; ToolchainMissing (one line) when one is absent."""
    tools = (*COMPILER_TOOLS, *EMULATOR_TOOLS) if emulator else COMPILER_TOOLS
    problem = missing(tools)
    if problem is not None:
        raise ToolchainMissing(problem)

    def which(name: str) -> str:
        path = shutil.which(name)
        assert path is not None  # checked above
        return path

    return Toolchain(gcc=which("arm-none-eabi-gcc"), nm=which("arm-none-eabi-nm"),
                     objdump=which("arm-none-eabi-objdump"),
                     qemu=which("qemu-system-arm") if emulator else None)
