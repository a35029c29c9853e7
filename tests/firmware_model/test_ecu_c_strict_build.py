"""The C firmware (firmware_model/c, not target/) builds warning-free under strict flags,
has no floating point, passes cppcheck, and its stack use is static and within budget.

* gcc with ``-std=c99 -Wall -Wextra -Werror -pedantic -Wconversion -Wshadow
  -mgeneral-regs-only`` at -O0 and -O2 (``-mgeneral-regs-only`` makes gcc reject
  floating point on x86-64; a file with a double is shown to fail), clang with the
  same flags minus the gcc-only ones, cppcheck without findings;
* ``-fstack-usage``: every function's frame is static (no VLA, no alloca) and at most
  :data:`STACK_BUDGET_BYTES`; ``-fcallgraph-info=su``: the call graph has no cycle
  (no recursion) and the deepest chain below ``ecu_step`` fits the budget too;
* for the target (arm-none-eabi-gcc, Cortex-M4, soft float) no object needs a
  floating-point helper of libgcc, the code and constants fit :data:`FLASH_BUDGET_BYTES`
  and the task state :data:`RAM_BUDGET_BYTES`.

Each figure is in the assertion message (and printed with ``-s``).
"""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

from firmware_model.c_build import C_DIR, c_sources

SOURCES = [Path(p) for p in c_sources()]
STRICT = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-Wconversion", "-Wshadow"]
GCC_ONLY = ["-mgeneral-regs-only", "-fstack-usage"]
STACK_BUDGET_BYTES = 512  # the target's stack for the task (issue: 512 B)
FLASH_BUDGET_BYTES = 16 * 1024
RAM_BUDGET_BYTES = 2 * 1024
#: the in_range function pointers of the receive channels (ecu.c RX_CONFIG): the
#: targets of the one indirect call (com_rx_frame)
#: libc's memory routines the compiler may call (the codec's memset, copy loops turned
#: into memmove): leaf functions, counted with this allowance each
LIBC_LEAF = {"memset": 64, "memcpy": 64, "memmove": 64}
INDIRECT_TARGETS = ("ecu_io_clamp_force_in_range", "ecu_io_motor_state_in_range",
                    "ecu_io_brake_request_in_range")
ARM = ["-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=soft", "-Os", "-ffunction-sections", "-fdata-sections"]
#: libgcc's soft-float and conversion helpers (ARM EABI and generic names)
FLOAT_HELPER = re.compile(r"^(__aeabi_[df]|__aeabi_[ui]2[df]|__aeabi_l2[df]|__aeabi_ul2[df]"
                          r"|__(add|sub|mul|div|neg|cmp|eq|ne|lt|le|gt|ge|unord)[sdt]f[23]"
                          r"|__(fix|float|extend|trunc)\w*)")

requires_gcc = pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc is not installed")


def _compile(cc: str, flags: list[str], src: Path, out_dir: Path) -> subprocess.CompletedProcess[str]:
    obj = out_dir / (src.stem + ".o")
    return subprocess.run([cc, *flags, "-I", str(C_DIR), "-c", str(src), "-o", str(obj)],
                          capture_output=True, text=True, timeout=120, cwd=out_dir)


def test_the_firmware_sources_are_there() -> None:
    names = {p.name for p in SOURCES}
    for required in ("ecu.c", "com.c", "e2e_p02.c", "fuzzy_fixed.c", "stiffness.c", "emb.c",
                     "ecu_generated.c"):
        assert required in names


@requires_gcc
@pytest.mark.parametrize("opt", ["-O0", "-O2"])
def test_gcc_strict_build(opt: str, tmp_path: Path) -> None:
    for src in SOURCES:
        proc = _compile("gcc", [*STRICT, *GCC_ONLY, opt], src, tmp_path)
        assert proc.returncode == 0, f"gcc {opt} {src.name}:\n{proc.stderr}"


@requires_gcc
def test_the_strict_flags_reject_floating_point(tmp_path: Path) -> None:
    """-mgeneral-regs-only is a real guard: a double in a function signature or
    arithmetic does not compile (so the firmware above has none that reaches codegen)."""
    for i, code in enumerate(("double twice(double x) { return x * 2.0; }\n",
                              "int scaled(int a) { double x = a; return (int)(x * 1.5); }\n")):
        src = tmp_path / f"float{i}.c"
        src.write_text(code)
        proc = _compile("gcc", [*STRICT, *GCC_ONLY, "-O2"], src, tmp_path)
        assert proc.returncode != 0, f"gcc accepted floating point under the strict flags:\n{code}"
        assert "SSE" in proc.stderr or "register" in proc.stderr, proc.stderr


def test_no_floating_point_or_heap_in_the_sources() -> None:
    """Text check on top of the compiler's: no float/double type, no heap, no VLA-prone
    alloca, in code (comments stripped)."""
    forbidden = re.compile(r"\b(float|double|long\s+double|malloc|calloc|realloc|free|alloca)\b")
    for path in [*SOURCES, *sorted(C_DIR.glob("*.h"))]:
        code = re.sub(r"/\*.*?\*/|//[^\n]*", "", path.read_text(encoding="utf-8"), flags=re.DOTALL)
        found = forbidden.findall(code)
        assert not found, f"{path.name}: {sorted(set(found))}"


@pytest.mark.skipif(shutil.which("clang") is None, reason="clang is not installed")
@pytest.mark.parametrize("opt", ["-O0", "-O2"])
def test_clang_strict_build(opt: str, tmp_path: Path) -> None:
    for src in SOURCES:
        proc = _compile("clang", [*STRICT, opt], src, tmp_path)
        assert proc.returncode == 0, f"clang {opt} {src.name}:\n{proc.stderr}"


@pytest.mark.skipif(shutil.which("cppcheck") is None, reason="cppcheck is not installed")
def test_cppcheck_has_no_findings(tmp_path: Path) -> None:
    proc = subprocess.run(
        ["cppcheck", "--enable=warning,style,performance,portability", "--error-exitcode=1",
         "--std=c99", "--quiet", f"--cppcheck-build-dir={tmp_path}", "-I", str(C_DIR),
         *map(str, SOURCES)],
        capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0 and not proc.stderr.strip(), proc.stderr


def _stack_usage(cc: str, flags: list[str], tmp_path: Path) -> tuple[dict[str, tuple[int, str]], dict[str, set[str]]]:
    """Per function (bytes, qualifier) from the .su files, and the call graph from the .ci files."""
    for src in SOURCES:
        proc = _compile(cc, [*flags, "-fstack-usage", "-fcallgraph-info=su"], src, tmp_path)
        assert proc.returncode == 0, proc.stderr
    frames: dict[str, tuple[int, str]] = {}
    for su in sorted(tmp_path.glob("*.su")):
        for line in su.read_text().splitlines():
            where, size, qualifier = line.split("\t")
            frames[where.rsplit(":", 1)[-1]] = (int(size), qualifier)
    calls: dict[str, set[str]] = {}
    edge = re.compile(r'edge: \{ sourcename: "(\w+)" targetname: "(\w+)"')
    for ci in sorted(tmp_path.glob("*.ci")):
        for src_fn, dst_fn in edge.findall(ci.read_text()):
            targets = INDIRECT_TARGETS if dst_fn == "__indirect_call" else (dst_fn,)
            calls.setdefault(src_fn, set()).update(targets)
    return frames, calls


def _deepest_chain(root: str, frames: dict[str, tuple[int, str]], calls: dict[str, set[str]]) -> int:
    """Stack bytes of the deepest call chain from ``root`` (asserts the graph is acyclic)."""
    depth: dict[str, int] = {}
    visiting: set[str] = set()

    def chain(fn: str, path: tuple[str, ...]) -> int:
        if fn in depth:
            return depth[fn]
        assert fn not in visiting, f"recursion: {' -> '.join(path + (fn,))}"
        assert fn in frames or fn in LIBC_LEAF, f"{fn}: no stack figure (called from {path})"
        visiting.add(fn)
        own = frames[fn][0] if fn in frames else LIBC_LEAF[fn]
        depth[fn] = own + max((chain(g, path + (fn,)) for g in calls.get(fn, ())), default=0)
        visiting.discard(fn)
        return depth[fn]

    return chain(root, ())


def _check_stack(cc: str, flags: list[str], tmp_path: Path, what: str) -> None:
    frames, calls = _stack_usage(cc, flags, tmp_path)
    assert "ecu_step" in frames and "ecu_init" in frames
    dynamic = {f: q for f, (_, q) in frames.items() if q != "static"}
    assert not dynamic, f"functions with a dynamic stack frame: {dynamic}"
    worst_fn, (worst, _) = max(frames.items(), key=lambda kv: kv[1][0])
    report = ", ".join(f"{f} {n} B" for f, (n, _) in sorted(frames.items(), key=lambda kv: -kv[1][0])[:6])
    step, init = (_deepest_chain(root, frames, calls) for root in ("ecu_step", "ecu_init"))
    print(f"\n{what}: largest frames {report}; deepest chain ecu_step {step} B, ecu_init {init} B")
    assert worst <= STACK_BUDGET_BYTES, f"worst frame {worst_fn}: {worst} B > {STACK_BUDGET_BYTES} B ({report})"
    assert step <= STACK_BUDGET_BYTES, f"ecu_step's deepest call chain needs {step} B ({what})"
    assert init <= STACK_BUDGET_BYTES, f"ecu_init's deepest call chain needs {init} B ({what})"


@requires_gcc
def test_stack_use_is_static_and_within_budget(tmp_path: Path) -> None:
    _check_stack("gcc", [*STRICT, *GCC_ONLY, "-O2"], tmp_path, "x86-64 gcc -O2")


@pytest.mark.skipif(shutil.which("arm-none-eabi-gcc") is None, reason="arm-none-eabi-gcc is not installed")
def test_cortex_m4_build_has_no_float_helpers_and_fits(tmp_path: Path) -> None:
    for src in SOURCES:
        proc = _compile("arm-none-eabi-gcc", [*STRICT, *ARM], src, tmp_path)
        assert proc.returncode == 0, f"arm-none-eabi-gcc {src.name}:\n{proc.stderr}"
    objects = sorted(tmp_path.glob("*.o"))
    undefined = subprocess.run(["arm-none-eabi-nm", "-u", *map(str, objects)], capture_output=True,
                               text=True, check=True).stdout.split()
    helpers = sorted({s for s in undefined if FLOAT_HELPER.match(s)})
    assert not helpers, f"the firmware needs floating-point helpers: {helpers}"
    sizes = subprocess.run(["arm-none-eabi-size", "-t", *map(str, objects)], capture_output=True,
                           text=True, check=True).stdout.splitlines()
    text, data, bss = (int(v) for v in sizes[-1].split()[:3])
    print(f"\nCortex-M4 -Os objects: text {text} B, data {data} B, bss {bss} B")
    assert text + data <= FLASH_BUDGET_BYTES, f"flash: {text + data} B > {FLASH_BUDGET_BYTES} B"
    # the task state's size on the target
    probe = tmp_path / "probe.c"
    probe.write_text('#include "ecu.h"\nunsigned char ecu_state_size_probe[sizeof(ecu_state_t)];\n')
    proc = _compile("arm-none-eabi-gcc", [*STRICT, *ARM], probe, tmp_path)
    assert proc.returncode == 0, proc.stderr
    nm = subprocess.run(["arm-none-eabi-nm", "-S", str(tmp_path / "probe.o")], capture_output=True,
                        text=True, check=True).stdout
    size = int(next(line for line in nm.splitlines() if "ecu_state_size_probe" in line).split()[1], 16)
    print(f"sizeof(ecu_state_t) on the target: {size} B")
    assert size + bss + data <= RAM_BUDGET_BYTES, f"RAM: state {size} B + data/bss {data + bss} B"
    arm_dir = tmp_path / "stack"
    arm_dir.mkdir()
    _check_stack("arm-none-eabi-gcc", [*STRICT, *ARM], arm_dir, "Cortex-M4 gcc -Os")
