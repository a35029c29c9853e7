"""The functions of a linked image as objdump disassembles them: address, instructions,
the functions each one calls and the stack its prologue reserves.

For :mod:`hil.firmware.stack`: the call edges the compiler's .ci files may not show
(library code: newlib, libgcc) and the frames of functions compiled without
``-fstack-usage``. A frame from the disassembly is the sum of every ``push``/``stmdb
sp!``, ``vpush`` and ``sub sp`` in the function, an upper bound when the function has
several paths.
"""

from __future__ import annotations

import re
import subprocess
from dataclasses import dataclass, field
from pathlib import Path

from hil.firmware.toolchain import Toolchain

_FUNC = re.compile(r"^([0-9a-f]+) <([^>]+)>:$")
_INSN = re.compile(r"^\s*([0-9a-f]+):\s+(\S+)(?:\s+(.*))?$")
_TARGET = re.compile(r"^[0-9a-f]+ <([^>+]+)(?:\+0x[0-9a-f]+)?>$")  # <function+offset>
_REGS = re.compile(r"\{([^}]*)\}")
_SUB_SP = re.compile(r"^sp,\s*(?:sp,\s*)?#(\d+)")
CALLS = frozenset({"bl", "blx"})
#: a branch (conditional too) to another function: a tail call
_BRANCH = re.compile(r"^(?:b(?:eq|ne|cs|hs|cc|lo|mi|pl|vs|vc|hi|ls|ge|lt|gt|le|al)?|cbn?z)(?:\.[wn])?$")


@dataclass
class Function:
    name: str
    address: int
    frame_bytes: int = 0
    calls: set[str] = field(default_factory=set)
    indirect_calls: int = 0  # blx rN / bx rN other than bx lr


def _register_bytes(regs: str) -> int:
    n = 0
    for part in regs.split(","):
        part = part.strip()
        if "-" in part:  # r4-r7, d8-d11, s16-s31
            lo, hi = part.split("-")
            count = int(hi[1:]) - int(lo[1:]) + 1
            n += count * (8 if lo.startswith("d") else 4)
        elif part:
            n += 8 if part.startswith("d") else 4
    return n


def _frame_effect(op: str, args: str) -> int:
    base = op.split(".")[0]
    if base in ("push", "vpush") or (base in ("stmdb", "stmfd") and args.startswith("sp!")):
        regs = _REGS.search(args)
        return _register_bytes(regs.group(1)) if regs else 0
    if base in ("sub", "subw", "subs") and (m := _SUB_SP.match(args)):
        return int(m.group(1))
    return 0


def functions(tc: Toolchain, elf: Path) -> dict[str, Function]:
    """Every function symbol of ``elf``'s code with its frame and its callees."""
    out = subprocess.run([tc.objdump, "-d", "--no-show-raw-insn", str(elf)], capture_output=True,
                         text=True, check=True, timeout=120, stdin=subprocess.DEVNULL).stdout
    funcs: dict[str, Function] = {}
    current: Function | None = None
    for line in out.splitlines():
        if m := _FUNC.match(line):
            current = funcs.setdefault(m.group(2), Function(m.group(2), int(m.group(1), 16)))
            continue
        m = _INSN.match(line)
        if current is None or m is None:
            continue
        op, args = m.group(2), (m.group(3) or "").split(";")[0].split("@")[0].strip()
        current.frame_bytes += _frame_effect(op, args)
        target = _TARGET.match(args)
        if op in CALLS or _BRANCH.match(op):
            if target is not None and target.group(1) != current.name:
                current.calls.add(target.group(1))
            elif op in CALLS and target is None:
                current.indirect_calls += 1
        elif op == "bx" and args != "lr":
            current.indirect_calls += 1
    return funcs


_RELOC = re.compile(r"^[0-9a-f]+\s+(R_ARM_\w+)\s+(\S+)$")
#: relocations that take an address (not a call or a branch)
ADDRESS_RELOCS = frozenset({"R_ARM_ABS32", "R_ARM_THM_MOVW_ABS_NC", "R_ARM_THM_MOVT_ABS",
                            "R_ARM_REL32", "R_ARM_PREL31"})


def address_taken(tc: Toolchain, objects: list[Path]) -> set[str]:
    """Symbols whose address the objects take (the possible targets of an indirect
    call, once filtered to functions); a section symbol ``.text.f`` (a static function
    under -ffunction-sections) counts as ``f``."""
    out = subprocess.run([tc.objdump, "-r", *map(str, objects)], capture_output=True, text=True,
                         check=True, timeout=120, stdin=subprocess.DEVNULL).stdout
    taken: set[str] = set()
    for line in out.splitlines():
        m = _RELOC.match(line.strip())
        if m and m.group(1) in ADDRESS_RELOCS:
            symbol = m.group(2).split("+")[0].split("-")[0]
            taken.add(symbol[len(".text."):] if symbol.startswith(".text.") else symbol)
    return taken
