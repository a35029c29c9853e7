"""An image run on QEMU's mps2-an386 (Cortex-M4), bounded, with exact instruction counts.

The harness talks to the host by ARM semihosting (files in QEMU's working directory, the
exit status by SYS_EXIT_EXTENDED), so a run is one process:
``qemu-system-arm -M mps2-an386 -cpu cortex-m4 -nographic -semihosting-config
enable=on,target=native -kernel IMAGE``, killed when it outlives its timeout.

Instruction counts. QEMU 7.2 as packaged has no TCG plugins, and the emulated M4 has
no cycle counter (the DWT is not modelled); ``-icount shift=0`` makes the virtual clock
advance 1 ns per instruction, but the only timers the harness could read (SysTick, the
CMSDK timers) tick at the board's 25 MHz, i.e. every 40 instructions: not exact. So
the count comes from QEMU's execution log: ``-singlestep`` makes every translation
block one guest instruction, ``-d exec,nochain`` logs one ``Trace`` line per executed
block (chaining off, so no block runs without its line), and the log goes to a FIFO
read while QEMU runs (a run executes tens of millions of instructions; the log is not
kept). A :class:`CallSite` is a ``bl`` of the harness and its return address (the
instruction after it, executed once per call: the call sites in target_step.c and
probe.c are never tail calls); the instructions of one call, callees included, are
the ``Trace`` lines strictly between the line of the ``bl`` and the line of the return
address. :mod:`hil.firmware.counter_proof` checks the count on probes whose counts are
known (an IT block and a nested call included) to the instruction.

The figure is instructions, not cycles: QEMU does not model the M4's pipeline (loads,
taken branches, multi-register pushes and divisions take more than one cycle, flash
wait states come on top).
"""

from __future__ import annotations

import contextlib
import os
import re
import subprocess
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from hil.firmware.toolchain import Toolchain

MACHINE = "mps2-an386"
CPU = "cortex-m4"
EXEC_LOG_FIFO = "exec-log.fifo"
READ_CHUNK_BYTES = 1 << 20
RELEASE_TIMEOUT_S = 10.0  # for the log reader to finish once QEMU has exited
_TRACE = b"\nTrace "


class QemuError(RuntimeError):
    """QEMU could not run the image to its end (timeout, no such call site, bad log)."""


@dataclass(frozen=True)
class CallSite:
    """One ``bl`` of ``caller`` to ``callee`` and the address it returns to."""

    caller: str
    callee: str
    bl_pc: int
    return_pc: int


@dataclass
class QemuRun:
    """One finished run."""

    exit_code: int
    stdout: str
    stderr: str
    wall_s: float
    #: per call site (keyed by callee), the instructions of every call, in order
    instructions: dict[str, list[int]] = field(default_factory=dict)


_INSN = re.compile(r"^\s*([0-9a-f]+):\s+(\S+)(?:\s+(.*))?$")


def find_call_site(tc: Toolchain, elf: Path, caller: str, callee: str) -> CallSite:
    """The one ``bl callee`` inside ``caller`` and its return address (objdump)."""
    proc = subprocess.run([tc.objdump, "-d", "--no-show-raw-insn", f"--disassemble={caller}",
                           str(elf)], capture_output=True, text=True, check=True, timeout=60,
                          stdin=subprocess.DEVNULL)
    insns = [m.groups() for m in map(_INSN.match, proc.stdout.splitlines()) if m]
    calls = [i for i, (_pc, op, args) in enumerate(insns)
             if op == "bl" and args is not None and args.endswith(f"<{callee}>")]
    if len(calls) != 1 or calls[0] + 1 >= len(insns):
        raise QemuError(f"{elf.name}: {caller} has {len(calls)} calls of {callee} "
                        "(one bl with an instruction after it expected)")
    i = calls[0]
    return CallSite(caller, callee, int(insns[i][0], 16), int(insns[i + 1][0], 16))


class ExecLogCounter:
    """Streaming count of the ``Trace`` lines between each call site's bl and return.

    Fed the log in chunks (:meth:`feed`); only the lines holding a marker address are
    matched, the lines between them are counted with ``bytes.count``.
    """

    def __init__(self, sites: Sequence[CallSite]) -> None:
        self.counts: dict[str, list[int]] = {s.callee: [] for s in sites}
        self.lines = 0
        self._role: dict[bytes, tuple[str, bool]] = {}
        for s in sites:
            self._role[b"%08x" % s.bl_pc] = (s.callee, True)
            self._role[b"%08x" % s.return_pc] = (s.callee, False)
        alternatives = b"|".join(re.escape(k) for k in self._role) or b"(?!)"
        # "Trace <cpu>: <host ptr> [<cs_base>/<pc>/<flags>/<cflags>] <symbol>"
        self._marker = re.compile(rb"\nTrace \d+: \S+ \[[0-9a-f]+/(" + alternatives + rb")/")
        self._open: str | None = None  # callee of the call in progress
        self._open_lines = 0
        self._tail = b"\n"

    def feed(self, chunk: bytes) -> None:
        data = self._tail + chunk
        end = data.rfind(b"\n")
        block, self._tail = data[:end], data[end:]
        self.lines += block.count(_TRACE)
        pos = 0
        for m in self._marker.finditer(block):
            callee, is_call = self._role[m.group(1)]
            if self._open is not None:
                self._open_lines += block.count(_TRACE, pos, m.start())
            if is_call:
                if self._open is not None:
                    raise QemuError(f"call of {callee} while the call of {self._open} runs")
                self._open, self._open_lines = callee, 0
                pos = m.start() + 1  # the bl's own line is not counted
            else:
                if self._open != callee:
                    raise QemuError(f"return to the call site of {callee} without its call")
                self.counts[callee].append(self._open_lines)
                self._open = None
            pos = max(pos, m.start() + 1)
        if self._open is not None:
            self._open_lines += block.count(_TRACE, pos)

    def finish(self) -> dict[str, list[int]]:
        self.feed(b"\n")
        if self._open is not None:
            raise QemuError(f"the log ends inside a call of {self._open}")
        return self.counts


def command(tc: Toolchain, elf: Path, *, exec_log: Path | None = None) -> list[str]:
    """The QEMU command line (with ``exec_log``: one log line per instruction)."""
    assert tc.qemu is not None
    argv = [tc.qemu, "-M", MACHINE, "-cpu", CPU, "-nographic", "-monitor", "none",
            "-serial", "none", "-semihosting-config", "enable=on,target=native",
            "-kernel", str(elf)]
    if exec_log is not None:
        argv += ["-singlestep", "-d", "exec,nochain", "-D", str(exec_log)]
    return argv


def _drain(path: Path, counter: ExecLogCounter, errors: list[BaseException]) -> None:
    try:
        with open(path, "rb", buffering=0) as fifo:
            while chunk := fifo.read(READ_CHUNK_BYTES):
                counter.feed(chunk)
    except BaseException as err:  # noqa: BLE001 - handed to the caller's thread
        errors.append(err)


def _release(reader: threading.Thread, fifo: Path) -> None:
    """End the reader: when QEMU never opened the log, open and close its write end."""
    deadline = time.monotonic() + RELEASE_TIMEOUT_S
    while reader.is_alive() and time.monotonic() < deadline:
        with contextlib.suppress(OSError):  # ENXIO: the reader has not opened it yet
            os.close(os.open(fifo, os.O_WRONLY | os.O_NONBLOCK))
        reader.join(timeout=0.05)
    reader.join(timeout=RELEASE_TIMEOUT_S)


def run(tc: Toolchain, elf: Path, workdir: Path, *, timeout_s: float,
        sites: Sequence[CallSite] = ()) -> QemuRun:
    """Run ``elf`` with ``workdir`` as its semihosting directory; with ``sites``, count
    the instructions of each of their calls. QemuError on timeout."""
    fifo = workdir / EXEC_LOG_FIFO if sites else None
    counter = ExecLogCounter(sites)
    errors: list[BaseException] = []
    reader = None
    if fifo is not None:
        with contextlib.suppress(FileNotFoundError):
            fifo.unlink()
        os.mkfifo(fifo)
        reader = threading.Thread(target=_drain, args=(fifo, counter, errors), daemon=True)
        reader.start()
    start = time.perf_counter()
    proc = subprocess.Popen(command(tc, elf, exec_log=fifo), cwd=workdir, stdin=subprocess.DEVNULL,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        out, err = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()
        raise QemuError(f"{elf.name}: QEMU still running after {timeout_s:g} s (killed)") from None
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        if reader is not None and fifo is not None:
            _release(reader, fifo)
            with contextlib.suppress(FileNotFoundError):
                fifo.unlink()
    wall_s = time.perf_counter() - start
    if errors:
        raise errors[0]
    counts = counter.finish() if sites else {}
    if sites and counter.lines == 0:
        raise QemuError(f"{elf.name}: QEMU wrote no execution log (exit {proc.returncode}): "
                        f"{err.decode(errors='replace').strip()}")
    return QemuRun(exit_code=proc.returncode, stdout=out.decode(errors="replace"),
                   stderr=err.decode(errors="replace"), wall_s=wall_s, instructions=counts)
