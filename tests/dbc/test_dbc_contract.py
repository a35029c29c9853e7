"""dbc/emb.dbc against architecture.md, scaling.py and the COM layer's needs."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import cantools
import pytest

from firmware_model.com_contract import DEFAULT_DBC_PATH, VALUE_TABLES, load_contract
from firmware_model.scaling import CLAMP_FORCE, VOLTAGE

CANTOOLS = Path(sys.executable).with_name("cantools")
DB = cantools.database.load_file(DEFAULT_DBC_PATH, strict=True)

# architecture.md: ID, frame, sender, receivers, cycle, DLC
ARCHITECTURE = [
    (0x0A0, "ECU_VoltageCmd", "EMB_ECU", {"EMB_CORNER"}, 1, 4),
    (0x0B0, "CORNER_ClampForce", "EMB_CORNER", {"EMB_ECU"}, 1, 4),
    (0x0C0, "CORNER_MotorState", "EMB_CORNER", {"EMB_ECU"}, 10, 8),
    (0x100, "VCU_BrakeRequest", "VCU", {"EMB_ECU"}, 10, 4),
    (0x180, "ECU_Status", "EMB_ECU", {"VCU"}, 10, 8),
]


def test_loads_strict_with_the_three_nodes() -> None:
    assert sorted(n.name for n in DB.nodes) == ["EMB_CORNER", "EMB_ECU", "VCU"]
    assert len(DB.messages) == len(ARCHITECTURE)


@pytest.mark.parametrize(("frame_id", "name", "sender", "receivers", "cycle_ms", "dlc"), ARCHITECTURE)
def test_frames_as_architecture_md(
    frame_id: int, name: str, sender: str, receivers: set[str], cycle_ms: int, dlc: int
) -> None:
    msg = DB.get_message_by_name(name)
    assert msg.frame_id == frame_id
    assert not msg.is_extended_frame
    assert msg.senders == [sender]
    assert msg.cycle_time == cycle_ms
    assert msg.length == dlc
    assert msg.dbc.attributes["VFrameFormat"].value == 0  # StandardCAN
    assert msg.comment
    for sig in msg.signals:
        assert set(sig.receivers) == receivers, sig.name
        assert sig.comment, sig.name
        assert sig.byte_order == "little_endian"


@pytest.mark.parametrize("name", [a[1] for a in ARCHITECTURE])
def test_every_frame_has_profile2_crc_and_counter(name: str) -> None:
    msg = DB.get_message_by_name(name)
    crc = [s for s in msg.signals if s.name.endswith("_CRC")]
    counter = [s for s in msg.signals if s.name.endswith("_Counter")]
    assert [(s.start, s.length, s.is_signed) for s in crc] == [(0, 8, False)]
    assert [(s.start, s.length, s.is_signed) for s in counter] == [(8, 4, False)]
    assert msg.dbc.attributes["E2E_Profile"].value == "P02"
    ids = [int(t, 0) for t in msg.dbc.attributes["E2E_DataIDList"].value.split()]
    assert len(ids) == 16


def test_data_ids_are_distinct_per_frame() -> None:
    contract = load_contract()
    firsts = [f.data_id_list[0] for f in contract.frames]
    assert len(set(firsts)) == len(firsts)


def test_classic_can_500_kbit() -> None:
    attrs = DB.dbc.attributes
    assert attrs["BusType"].value == "CAN"
    assert attrs["Baudrate"].value == 500_000
    assert load_contract().baudrate == 500_000


FORCE_SIGNALS = [
    ("CORNER_ClampForce", "ClampForce_Measured"),
    ("VCU_BrakeRequest", "BrakeRequest_ClampForce"),
    ("ECU_Status", "Status_ClampForce"),
    ("ECU_Status", "Status_ForceRequest"),
]


@pytest.mark.parametrize(("frame", "signal"), FORCE_SIGNALS)
def test_force_signals_match_scaling_py(frame: str, signal: str) -> None:
    sig = DB.get_message_by_name(frame).get_signal_by_name(signal)
    assert (sig.scale, sig.offset, sig.length, sig.is_signed, sig.unit) == (CLAMP_FORCE.lsb, 0, 16, False, "N")
    assert (sig.minimum, sig.maximum) == (CLAMP_FORCE.valid_min * CLAMP_FORCE.lsb, CLAMP_FORCE.valid_max * CLAMP_FORCE.lsb)
    sc = load_contract().scaling(frame, signal)
    assert (sc.raw_min, sc.raw_max, sc.valid_min, sc.valid_max) == (
        CLAMP_FORCE.raw_min, CLAMP_FORCE.raw_max, CLAMP_FORCE.valid_min, CLAMP_FORCE.valid_max)
    assert sig.maximum >= 40_000  # sized for a 40 kN brake


def test_voltage_signal_matches_scaling_py() -> None:
    sig = DB.get_message_by_name("ECU_VoltageCmd").get_signal_by_name("VoltageCmd_MotorVoltage")
    assert (sig.scale, sig.offset, sig.length, sig.is_signed, sig.unit) == (VOLTAGE.lsb, 0, 16, True, "V")
    assert (sig.minimum, sig.maximum) == (-24, 24)
    sc = load_contract().scaling("ECU_VoltageCmd", "VoltageCmd_MotorVoltage")
    assert (sc.raw_min, sc.raw_max, sc.valid_min, sc.valid_max) == (
        VOLTAGE.raw_min, VOLTAGE.raw_max, VOLTAGE.valid_min, VOLTAGE.valid_max)


@pytest.mark.parametrize(("frame", "signal"), list(VALUE_TABLES))
def test_value_tables_match_the_enums(frame: str, signal: str) -> None:
    sig = DB.get_message_by_name(frame).get_signal_by_name(signal)
    enum = VALUE_TABLES[(frame, signal)]
    assert {int(k): str(v) for k, v in sig.choices.items()} == {m.value: m.name for m in enum}
    assert (sig.minimum, sig.maximum) == (min(enum).value, max(enum).value)


def test_cantools_dump_works() -> None:
    out = subprocess.run([str(CANTOOLS), "dump", str(DEFAULT_DBC_PATH)], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    for name in [a[1] for a in ARCHITECTURE]:
        assert f"Name:           {name}" in out.stdout
    assert "Cycle time:     10 ms" in out.stdout
