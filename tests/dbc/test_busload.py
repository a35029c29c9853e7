"""Bus load with worst-case bit stuffing, and `emb-hil dbc report|check`."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from firmware_model.com_contract import DEFAULT_DBC_PATH, load_contract
from hil.bus.load import bus_load, frame_bits
from hil.cli import main

EMB_HIL = Path(sys.executable).with_name("emb-hil")


def brute_force_worst_stuff_bits(n_bits: int) -> int:
    """Most stuff bits any bit string of n_bits can need (dynamic programming over
    the length of the current run of equal bits)."""
    # state: run length of equal bits at the end (1..5); value: max stuff bits so far
    best = {1: 0}
    for _ in range(n_bits - 1):
        nxt: dict[int, int] = {}
        for run, stuff in best.items():
            # next bit differs: run restarts at 1
            nxt[1] = max(nxt.get(1, -1), stuff)
            # next bit equal: run grows; at 5 a stuff bit of opposite value is inserted,
            # which starts a new run of length 1
            if run + 1 == 5:
                nxt[1] = max(nxt.get(1, -1), stuff + 1)
            else:
                nxt[run + 1] = max(nxt.get(run + 1, -1), stuff)
        best = nxt
    return max(best.values())


@pytest.mark.parametrize("dlc", range(9))
def test_worst_case_stuffing_formula(dlc: int) -> None:
    stuffed_region = 34 + 8 * dlc
    assert frame_bits(dlc) - frame_bits(dlc, stuffing=False) == brute_force_worst_stuff_bits(stuffed_region)
    assert frame_bits(dlc, stuffing=False) == 47 + 8 * dlc


def test_known_frame_lengths() -> None:
    assert frame_bits(8) == 135  # 270 us at 500 kbit/s (architecture.md)
    assert frame_bits(4) == 95
    assert frame_bits(8, extended=True) == 160
    with pytest.raises(ValueError):
        frame_bits(9)


def test_contract_load_below_50_percent() -> None:
    load = bus_load(load_contract())
    assert load.baudrate == 500_000
    by_name = {f.name: f for f in load.frames}
    assert by_name["ECU_VoltageCmd"].load_worst == pytest.approx(95 / 500_000 / 1e-3)
    assert by_name["CORNER_MotorState"].time_worst_us == pytest.approx(270.0)
    assert load.total_worst == pytest.approx((2 * 95 / 1e-3 + 2 * 135 / 1e-2 + 95 / 1e-2) / 500_000)
    assert load.total_worst < 0.5


def test_eight_byte_fast_frames_would_exceed_the_limit(tmp_path: Path) -> None:
    """Why the 1 ms frames are DLC 4: with DLC 8 the bus is over 50 %."""
    text = DEFAULT_DBC_PATH.read_text()
    text = text.replace("BO_ 160 ECU_VoltageCmd: 4", "BO_ 160 ECU_VoltageCmd: 8")
    text = text.replace("BO_ 176 CORNER_ClampForce: 4", "BO_ 176 CORNER_ClampForce: 8")
    path = tmp_path / "long.dbc"
    path.write_text(text)
    assert bus_load(load_contract(path)).total_worst > 0.5
    assert main(["dbc", "report", "--dbc", str(path)]) == 1


def test_report_prints_every_frame_and_writes_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out_json = tmp_path / "load.json"
    assert main(["dbc", "report", "--json", str(out_json)]) == 0
    text = capsys.readouterr().out
    for name in ("ECU_VoltageCmd", "CORNER_ClampForce", "CORNER_MotorState", "VCU_BrakeRequest", "ECU_Status"):
        assert name in text
    assert "total worst case 45.30%" in text
    figures = json.loads(out_json.read_text())
    assert figures["within_limit"] is True
    assert figures["total_load_worst"] == pytest.approx(0.453)
    assert len(figures["frames"]) == 5


def test_check_accepts_the_contract(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["dbc", "check", str(DEFAULT_DBC_PATH)]) == 0
    assert "OK" in capsys.readouterr().out


def test_check_rejects_a_weak_data_id_list(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from firmware_model.crc import crc8_h2f_linear

    d = crc8_h2f_linear(b"\x01\x00\x00")  # odd counters' Data ID: counter bit 0 flips pass
    weak = " ".join(f"0x{(0x10 if c % 2 == 0 else 0x10 ^ d):02X}" for c in range(16))
    text = DEFAULT_DBC_PATH.read_text().replace(
        '"0x10 0x10 0x10 0x10 0x10 0x10 0x10 0x10 0x10 0x10 0x10 0x10 0x10 0x10 0x10 0x10"', f'"{weak}"'
    )
    path = tmp_path / "weak.dbc"
    path.write_text(text)
    assert main(["dbc", "check", str(path)]) == 2
    err = capsys.readouterr().err
    assert "VCU_BrakeRequest" in err and err.count("\n") == 1


def test_invalid_dbc_is_one_line_exit_2(tmp_path: Path) -> None:
    bad = tmp_path / "bad.dbc"
    bad.write_text("BO_ 1 X: 9 Y\n garbage\n")
    out = subprocess.run(
        [str(EMB_HIL), "dbc", "report", "--dbc", str(bad)], capture_output=True, text=True, timeout=60
    )
    assert out.returncode == 2
    assert out.stderr.count("\n") == 1 and "Traceback" not in out.stderr
    assert str(bad) in out.stderr
