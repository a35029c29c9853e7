"""Flash and RAM of the firmware image (size.elf: the firmware alone, see
:mod:`hil.firmware.build`), from its section headers, against the goals.

Flash is every allocated section with contents whose load address is in code memory:
code (.text), constants (.rodata, the tables) and the initial values of .data, which
start-up copies to RAM. RAM is every allocated section whose run address is in data
memory: .data and .bss (the task state, the frame buffers of size_main.c). The stack is
not in either: :mod:`hil.firmware.stack` bounds it. The regions are read from the
linker script's MEMORY block. :func:`library_calls` lists what the firmware objects take
from the C and compiler libraries, and :data:`FORBIDDEN` what they must not (heap,
floating point).
"""

from __future__ import annotations

import re
import subprocess
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

from hil.firmware.build import LINKER_SCRIPT
from hil.firmware.toolchain import Toolchain

FLASH_GOAL_BYTES = 16 * 1024
RAM_GOAL_BYTES = 2 * 1024
STACK_GOAL_BYTES = 512

_REGION = re.compile(r"^\s*(\w+)\s*\([^)]*\)\s*:\s*ORIGIN\s*=\s*(0x[0-9A-Fa-f]+|\d+)\s*,"
                     r"\s*LENGTH\s*=\s*(\d+)\s*([KM]?)", re.M)
_SECTION = re.compile(r"^\s*\d+\s+(\S+)\s+([0-9a-f]+)\s+([0-9a-f]+)\s+([0-9a-f]+)\s+[0-9a-f]+"
                      r"\s+\S+\s*\n\s+(.*)$", re.M)
#: library symbols the firmware must not use: the heap, and floating point (libgcc's
#: soft-float routines: __aeabi_fadd, __aeabi_d2iz, __adddf3, __fixdfsi, ...; libm)
FORBIDDEN = re.compile(r"^(?:malloc|calloc|realloc|free|_sbrk|_malloc_r|_free_r"
                       r"|__aeabi_(?:[fd](?:add|sub|rsub|mul|div|neg|cmp\w*|2\w+)|c[fd]\w+|\w+2[fd])"
                       r"|__(?!aeabi_)\w*[sdtx]f\w*|(?:sqrt|pow|exp|log|sin|cos|floor|ceil)f?)$")


@dataclass(frozen=True)
class Section:
    name: str
    size_bytes: int
    vma: int
    lma: int
    flags: frozenset[str]


@dataclass
class SizeReport:
    flash_bytes: int
    ram_bytes: int
    sections: list[Section]
    flash_sections: dict[str, int] = field(default_factory=dict)
    ram_sections: dict[str, int] = field(default_factory=dict)
    largest_symbols: list[tuple[str, int, str]] = field(default_factory=list)  # name, bytes, region


def regions(script: Path = LINKER_SCRIPT) -> dict[str, tuple[int, int]]:
    """MEMORY regions of the linker script: name -> (origin, length in bytes)."""
    scale = {"": 1, "K": 1024, "M": 1024 * 1024}
    return {name: (int(origin, 0), int(length) * scale[unit])
            for name, origin, length, unit in _REGION.findall(script.read_text())}


def sections(tc: Toolchain, elf: Path) -> list[Section]:
    out = subprocess.run([tc.objdump, "-h", str(elf)], capture_output=True, text=True,
                         check=True, timeout=60, stdin=subprocess.DEVNULL).stdout
    return [Section(name, int(size, 16), int(vma, 16), int(lma, 16),
                    frozenset(f.strip() for f in flags.split(",")))
            for name, size, vma, lma, flags in _SECTION.findall(out)]


def _inside(address: int, region: tuple[int, int]) -> bool:
    return region[0] <= address < region[0] + region[1]


def measure(tc: Toolchain, elf: Path, script: Path = LINKER_SCRIPT, largest: int = 8) -> SizeReport:
    """Flash and RAM of ``elf`` (regions FLASH and RAM of ``script``)."""
    mem = regions(script)
    flash, ram = mem["FLASH"], mem["RAM"]
    secs = [s for s in sections(tc, elf) if "ALLOC" in s.flags and s.size_bytes > 0]
    in_flash = {s.name: s.size_bytes for s in secs if "CONTENTS" in s.flags and _inside(s.lma, flash)}
    in_ram = {s.name: s.size_bytes for s in secs if _inside(s.vma, ram)}
    symbols = []
    out = subprocess.run([tc.nm, "-S", "--size-sort", str(elf)], capture_output=True, text=True,
                         check=True, timeout=60, stdin=subprocess.DEVNULL).stdout
    for line in out.splitlines():
        parts = line.split()
        if len(parts) == 4:
            address, size, _kind, name = parts
            symbols.append((name, int(size, 16), "RAM" if _inside(int(address, 16), ram) else "flash"))
    symbols.sort(key=lambda s: (-s[1], s[0]))
    return SizeReport(flash_bytes=sum(in_flash.values()), ram_bytes=sum(in_ram.values()),
                      sections=secs, flash_sections=in_flash, ram_sections=in_ram,
                      largest_symbols=symbols[:largest])


def library_calls(tc: Toolchain, objects: Iterable[Path]) -> list[str]:
    """The symbols the objects use without defining them (from the C and compiler
    libraries, once the firmware's own objects are linked together)."""
    objects = list(objects)
    undefined: set[str] = set()
    defined: set[str] = set()
    for obj in objects:
        out = subprocess.run([tc.nm, str(obj)], capture_output=True, text=True, check=True,
                             timeout=60, stdin=subprocess.DEVNULL).stdout
        for line in out.splitlines():
            parts = line.split()
            if len(parts) == 2 and parts[0] == "U":
                undefined.add(parts[1])
            elif len(parts) == 3:
                defined.add(parts[2])
    return sorted(undefined - defined)


def forbidden(calls: Iterable[str]) -> list[str]:
    """The heap and floating-point routines among ``calls``."""
    return [c for c in calls if FORBIDDEN.match(c)]
