"""The firmware cross-built for the Cortex-M4 (hil.firmware.build): strict, within its
size goals, its stack bounded per call path. Real arm-none-eabi-gcc and binutils; a
tiny stand-in firmware of known sizes written here shows the measurements can fail."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from hil.firmware import build, disassembly, size, stack, toolchain

REASON = toolchain.missing(toolchain.COMPILER_TOOLS)
needs_gcc = pytest.mark.skipif(REASON is not None, reason=REASON or "")

STANDIN_H = """\
#ifndef ECU_H
#define ECU_H
#include <stddef.h>
#include <stdint.h>
typedef struct { uint32_t id; uint8_t dlc; uint8_t data[8]; } can_frame_t;
typedef struct { uint8_t key; } ecu_params_t;
extern const ecu_params_t ECU_DEFAULT_PARAMS;
typedef struct { uint32_t cycle; uint8_t buf[STANDIN_STATE_BYTES]; } ecu_state_t;
#define ECU_MAX_TX_FRAMES 2
int ecu_init(ecu_state_t *s, const ecu_params_t *p);
void ecu_step(ecu_state_t *s, const can_frame_t *rx, size_t n_rx, can_frame_t *tx, size_t *n_tx);
#endif
"""
STANDIN_C = """\
#include "ecu.h"
const ecu_params_t ECU_DEFAULT_PARAMS = { 7u };
int ecu_init(ecu_state_t *s, const ecu_params_t *p) { s->cycle = p->key; return 0; }
static uint8_t deep(const can_frame_t *rx, size_t n_rx)
{
    volatile uint8_t scratch[STANDIN_FRAME_BYTES];
    size_t i;
    for (i = 0u; i < sizeof scratch; i++) { scratch[i] = (uint8_t)i; }
    return (uint8_t)(scratch[n_rx % sizeof scratch] ^ (n_rx > 0u ? rx[0].data[0] : 0u));
}
void ecu_step(ecu_state_t *s, const can_frame_t *rx, size_t n_rx, can_frame_t *tx, size_t *n_tx)
{
    size_t j;
    s->buf[s->cycle % sizeof s->buf] = deep(rx, n_rx);
    tx[0].id = 0x100u; tx[0].dlc = 1u;
    for (j = 0u; j < 8u; j++) { tx[0].data[j] = 0u; }
    tx[0].data[0] = s->buf[s->cycle % sizeof s->buf];
    *n_tx = 1u;
    s->cycle++;
}
"""


def standin(folder: Path, state_bytes: int, frame_bytes: int, extra: str = "") -> Path:
    """A stand-in firmware with a state of ``state_bytes`` and a callee frame of at
    least ``frame_bytes``."""
    folder.mkdir(parents=True)
    defines = f"#define STANDIN_STATE_BYTES {state_bytes}u\n#define STANDIN_FRAME_BYTES {frame_bytes}u\n"
    (folder / "ecu.h").write_text(defines + STANDIN_H)
    (folder / "ecu.c").write_text(STANDIN_C + extra)
    return folder


@pytest.fixture(scope="module")
def tc() -> toolchain.Toolchain:
    return toolchain.find(emulator=False)


@pytest.fixture(scope="module")
def firmware(tc: toolchain.Toolchain, tmp_path_factory: pytest.TempPathFactory) -> build.FirmwareBuild:
    return build.build_firmware(tc, tmp_path_factory.mktemp("m4"))


@needs_gcc
def test_the_firmware_cross_builds_with_every_warning_an_error(firmware: build.FirmwareBuild) -> None:
    for flag in ("-mcpu=cortex-m4", "-mthumb", "-Os", "-std=c99", "-Werror", "-Wall", "-Wextra",
                 "-pedantic", "-Wconversion", "-Wshadow", "-Wvla", "-fstack-usage"):
        assert flag in build.CFLAGS
    assert {p.name for p in firmware.firmware_sources} >= {"ecu.c"}
    assert firmware.vectors_elf.stat().st_size > 0 and firmware.size_elf.stat().st_size > 0
    assert all(p.is_file() for p in (*firmware.su_files, *firmware.ci_files))


@needs_gcc
def test_a_warning_fails_the_build(tc: toolchain.Toolchain, tmp_path: Path) -> None:
    folder = standin(tmp_path / "fw", 16, 16, "uint8_t narrowed(uint32_t v);\n"
                     "uint8_t narrowed(uint32_t v) { return v; }\n")
    with pytest.raises(build.BuildError, match=r"-Werror=conversion"):
        build.build_firmware(tc, tmp_path / "out", folder)


@needs_gcc
def test_the_firmware_is_within_its_size_goals(tc: toolchain.Toolchain, firmware: build.FirmwareBuild) -> None:
    from hil.commands.firmware import size_figures

    fig = size_figures(tc, firmware)
    figures = (f"flash {fig['flash_bytes']} B (goal {fig['flash_goal_bytes']}), RAM {fig['ram_bytes']} B "
               f"(goal {fig['ram_goal_bytes']}), stack {fig['stack_worst_bytes']} B (goal "
               f"{fig['stack_goal_bytes']}), unbounded {fig['stack_unbounded']}, forbidden "
               f"{fig['forbidden_calls']}")
    assert fig["flash_bytes"] <= size.FLASH_GOAL_BYTES, figures
    assert fig["ram_bytes"] <= size.RAM_GOAL_BYTES, figures
    assert 0 < fig["stack_worst_bytes"] <= size.STACK_GOAL_BYTES, figures
    assert fig["stack_unbounded"] == [] and fig["forbidden_calls"] == [], figures
    assert fig["ok"], figures
    # the tables are in flash, the task state in RAM
    assert fig["flash_sections"].get(".rodata", 0) > 0 and fig["ram_bytes"] > 0, figures


@needs_gcc
def test_the_stack_analysis_finds_ecu_step_and_its_deepest_path(
        tc: toolchain.Toolchain, firmware: build.FirmwareBuild) -> None:
    image = disassembly.functions(tc, firmware.size_elf)
    report = stack.analyse(firmware.ci_files, firmware.su_files, image,
                           disassembly.address_taken(tc, list(firmware.firmware_objects)))
    step = report.worst("ecu_step")
    assert step.path[0] == "ecu_step" and step.frame_bytes > 0, step
    # the worst path's figure is the sum of its frames
    frames = [report.functions[name].frame_bytes for name in step.path]
    assert step.worst_bytes == sum(frames), (step, frames)
    # no callee goes deeper than the path found, but ecu_init and what only it calls
    init_path = report.worst("ecu_init").path
    for callee in report.functions.values():
        assert callee.worst_bytes <= step.worst_bytes or callee.name in init_path, callee
    assert report.unbounded == [], report.unbounded


@needs_gcc
def test_size_and_stack_follow_a_known_change(tc: toolchain.Toolchain, tmp_path: Path) -> None:
    """1000 more state bytes are 1000 more RAM bytes; a 400-byte callee frame is on the
    worst path of ecu_step; a float operation is refused."""
    small = build.build_firmware(tc, tmp_path / "a", standin(tmp_path / "fa", 100, 16))
    large = build.build_firmware(tc, tmp_path / "b", standin(tmp_path / "fb", 1100, 400))
    ram_small = size.measure(tc, small.size_elf).ram_bytes
    ram_large = size.measure(tc, large.size_elf).ram_bytes
    assert ram_large - ram_small == 1000, (ram_small, ram_large)
    report = stack.analyse(large.ci_files, large.su_files, disassembly.functions(tc, large.size_elf))
    step = report.worst("ecu_step")
    assert step.worst_bytes >= 400 and stack.short_name(step.path[1]) == "ecu.c:deep", step
    floating = build.build_firmware(tc, tmp_path / "c", standin(
        tmp_path / "fc", 16, 16, "int32_t scaled(int32_t v);\n"
        "int32_t scaled(int32_t v) { return (int32_t)((float)v * 1.5f); }\n"))
    calls = size.library_calls(tc, floating.firmware_objects)
    assert size.forbidden(calls), calls
    assert size.forbidden(size.library_calls(tc, small.firmware_objects)) == []


def _emb_hil(*argv: str, cwd: Path, env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "hil.cli", "firmware", *argv], cwd=cwd,
                          capture_output=True, text=True, timeout=600, env=env,
                          stdin=subprocess.DEVNULL)


@needs_gcc
def test_firmware_size_prints_the_figures_and_writes_json(tmp_path: Path) -> None:
    out = tmp_path / "size.json"
    done = _emb_hil("size", "--json", str(out), cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    doc = json.loads(out.read_text())
    assert f"flash {doc['flash_bytes']:>6} B" in done.stdout
    assert f"RAM   {doc['ram_bytes']:>6} B" in done.stdout
    assert f"stack {doc['stack_worst_bytes']:>6} B" in done.stdout
    assert doc["stack_roots"]["ecu_step"]["path"][0] == "ecu_step"


def test_a_missing_toolchain_is_one_line_and_exit_2(tmp_path: Path) -> None:
    """PATH with this Python only: no arm-none-eabi-gcc, no QEMU."""
    bindir = tmp_path / "bin"
    bindir.mkdir()
    os.symlink(sys.executable, bindir / "python3")
    env = {**os.environ, "PATH": str(bindir)}
    for verb in (["size"], ["check"]):
        done = _emb_hil(*verb, cwd=tmp_path, env=env)
        lines = done.stderr.strip().splitlines()
        assert done.returncode == 2 and len(lines) == 1, done.stderr
        assert "arm-none-eabi-gcc" in lines[0] and "not found" in lines[0], lines[0]
        assert done.stdout == ""
    assert shutil.which("arm-none-eabi-gcc", path=str(bindir)) is None


def test_a_firmware_dir_without_ecu_h_is_refused(tmp_path: Path) -> None:
    done = _emb_hil("size", "--firmware-dir", str(tmp_path), cwd=tmp_path)
    assert done.returncode == 2 and "no ecu.h" in done.stderr and done.stdout == "", done.stderr
