"""The C firmware on the emulated Cortex-M4 (QEMU mps2-an386) against the Python model:
every reference log of can/logs, frame for frame, bit for bit; the instruction counter
proven on code of known count; a changed firmware shows. Real compiler, real emulator."""

from __future__ import annotations

import json
import random
import subprocess
import sys
from pathlib import Path

import pytest

from firmware_model.frames import CanFrame
from hil.commands._firmware_vectors import log_vectors, random_vectors
from hil.firmware import build, counter_proof, disassembly, qemu, stack, target, toolchain
from hil.replay.reference_logs import reference_logs

REASON = toolchain.missing()
pytestmark = pytest.mark.skipif(REASON is not None, reason=REASON or "")
LOGS = reference_logs()
TIMEOUT_S = 600.0


@pytest.fixture(scope="module")
def tc() -> toolchain.Toolchain:
    return toolchain.find()


@pytest.fixture(scope="module")
def firmware(tc: toolchain.Toolchain, tmp_path_factory: pytest.TempPathFactory) -> build.FirmwareBuild:
    return build.build_firmware(tc, tmp_path_factory.mktemp("m4"))


def test_the_instruction_counter_is_exact_on_a_known_loop(tc: toolchain.Toolchain, tmp_path: Path) -> None:
    proof = counter_proof.prove(tc, tmp_path)
    assert proof.results_ok, proof
    assert proof.loop_counted == tuple(7 * n + 3 for n in proof.n), proof
    assert proof.nested_counted == tuple(14 * n + 13 for n in proof.n), proof
    assert proof.exact and len(proof.n) >= 5 and max(proof.n) >= 10_000, proof


@pytest.mark.parametrize("entry, path", LOGS, ids=[e["file"] for e, _p in LOGS])
def test_every_reference_log_is_bit_exact_on_the_m4(
        tc: toolchain.Toolchain, firmware: build.FirmwareBuild, tmp_path: Path,
        entry: dict, path: Path) -> None:
    vectors = log_vectors(path)
    assert vectors.cycle_rule == entry["ecu_cycle_rule"] and len(vectors.rx) == entry["cycles"]
    result = target.run_vectors(tc, firmware.vectors_elf, vectors.rx, tmp_path, timeout_s=TIMEOUT_S)
    diffs = target.compare(vectors.expected_tx, result.tx)
    assert diffs == [], [d.describe() for d in diffs[:5]]
    assert sum(map(len, result.tx)) == entry["replay_ecu"]["frames_compared"]
    assert len(result.instructions) == len(vectors.rx) and min(result.instructions) > 0
    # the stack the firmware used on the M4 stays inside the static bound
    report = stack.analyse(firmware.ci_files, firmware.su_files,
                           disassembly.functions(tc, firmware.size_elf),
                           disassembly.address_taken(tc, list(firmware.firmware_objects)))
    assert 0 < result.stack_peak_bytes <= report.worst("ecu_step").worst_bytes


def test_random_faulty_traffic_is_bit_exact_on_the_m4(
        tc: toolchain.Toolchain, firmware: build.FirmwareBuild, tmp_path: Path) -> None:
    """Lost, corrupt, repeated, late, babbling and out-of-range frames and timeouts
    (firmware_model.ecu_c_check.random_traffic) through the M4 firmware, uncounted."""
    vectors = random_vectors(1500, seed=3)
    assert max(map(len, vectors.rx)) > 3 and min(map(len, vectors.rx)) == 0  # babble, silence
    result = target.run_vectors(tc, firmware.vectors_elf, vectors.rx, tmp_path, timeout_s=TIMEOUT_S,
                                count=False)
    diffs = target.compare(vectors.expected_tx, result.tx)
    assert diffs == [], [d.describe() for d in diffs[:5]]
    assert sum(map(len, result.tx)) >= len(vectors.rx)


def test_a_changed_firmware_shows_as_differing_frames(tc: toolchain.Toolchain, tmp_path: Path) -> None:
    """The same sources with ecu_step wrapped: bit 0 of the first sent frame flipped."""
    mutant = tmp_path / "fw"
    mutant.mkdir()
    for src in build.FIRMWARE_DIR.iterdir():
        if src.is_file() and src.suffix in (".c", ".h"):
            (mutant / src.name).write_text(src.read_text())
    ecu_c = mutant / "ecu.c"
    assert ecu_c.read_text().count("void ecu_step(") == 1
    ecu_c.write_text(ecu_c.read_text().replace("void ecu_step(", "void ecu_step_original("))
    (mutant / "mutant.c").write_text(
        '#include "ecu.h"\n'
        "void ecu_step_original(ecu_state_t *s, const can_frame_t *rx, size_t n_rx,"
        " can_frame_t *tx, size_t *n_tx);\n"
        "void ecu_step(ecu_state_t *s, const can_frame_t *rx, size_t n_rx, can_frame_t *tx,"
        " size_t *n_tx)\n{\n    ecu_step_original(s, rx, n_rx, tx, n_tx);\n"
        "    if (*n_tx > 0u) {\n        tx[0].data[0] = (uint8_t)(tx[0].data[0] ^ 1u);\n    }\n}\n")
    fw = build.build_firmware(tc, tmp_path / "out", mutant)
    vectors = log_vectors(LOGS[0][1])
    result = target.run_vectors(tc, fw.vectors_elf, vectors.rx, tmp_path / "run",
                                timeout_s=TIMEOUT_S, count=False)
    diffs = target.compare(vectors.expected_tx, result.tx)
    assert len(diffs) == len(vectors.rx) and {d.index for d in diffs} == {0}, len(diffs)


def test_a_missing_frame_is_a_difference() -> None:
    a, b = CanFrame(0x100, b"\x01"), CanFrame(0x180, b"\x02\x03")
    diffs = target.compare([[a, b], [a]], [[a], [a, b]])
    assert [(d.cycle, d.index, d.expected, d.actual) for d in diffs] == [(0, 1, b, None), (1, 1, None, b)]


def _trace(pc: int) -> bytes:
    return b"Trace 0: 0x7f0000001000 [00800408/%08x/00000110/ff000201] sym\n" % pc


def test_the_exec_log_counter_is_the_same_for_any_chunking() -> None:
    """Synthetic log: calls of two sites with known counts, other lines in between, fed in
    random chunk sizes (a marker split across chunks included)."""
    sites = [qemu.CallSite("a", "f", 0x100, 0x104), qemu.CallSite("b", "g", 0x200, 0x204)]
    rnd = random.Random(7)
    log, want = [], {"f": [], "g": []}
    for _ in range(50):
        site = rnd.choice(sites)
        log += [_trace(0x300 + 2 * i) for i in range(rnd.randrange(5))]
        n = rnd.randrange(0, 40)
        log += [_trace(site.bl_pc), *(_trace(0x1000 + 2 * i) for i in range(n)),
                b"Stopped execution of TB chain before 0x7f00\n", _trace(site.return_pc)]
        want[site.callee].append(n)
    data = b"".join(log)
    for _trial in range(20):
        counter = qemu.ExecLogCounter(sites)
        pos = 0
        while pos < len(data):
            step = rnd.randrange(1, 200)
            counter.feed(data[pos:pos + step])
            pos += step
        assert counter.finish() == want


def test_firmware_check_cli_reports_every_log(tmp_path: Path) -> None:
    out = tmp_path / "check.json"
    logs = [str(p) for _e, p in LOGS[:2]]
    done = subprocess.run([sys.executable, "-m", "hil.cli", "firmware", "check", *logs, "--json",
                           str(out)], cwd=tmp_path, capture_output=True, text=True, timeout=900,
                          stdin=subprocess.DEVNULL)
    assert done.returncode == 0, done.stderr
    doc = json.loads(out.read_text())
    assert doc["ok"] and doc["counter_proof"]["exact"] and doc["totals"]["differing_frames"] == 0
    assert [Path(r["log"]).name for r in doc["logs"]] == [Path(p).name for p in logs]
    for row in doc["logs"]:
        assert row["instructions_per_cycle_max"] >= row["instructions_per_cycle_mean"] > 0
        assert f"{row['instructions_per_cycle_max']}" in done.stdout
    assert "0 differing" in done.stdout and "instruction counter exact" in done.stdout
