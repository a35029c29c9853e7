"""A DBC the COM layer cannot use is rejected with one line naming file and problem."""

from __future__ import annotations

from pathlib import Path

import pytest

from firmware_model.com_contract import DEFAULT_DBC_PATH, load_contract
from firmware_model.errors import InputError

GOOD = DEFAULT_DBC_PATH.read_text()


def variant(tmp_path: Path, old: str, new: str) -> Path:
    assert old in GOOD
    path = tmp_path / "variant.dbc"
    path.write_text(GOOD.replace(old, new))
    return path


CASES = [
    ("garbage", None, None, "not a valid DBC"),
    ("motorola", " SG_ ClampForce_Measured : 16|16@1+", " SG_ ClampForce_Measured : 23|16@0+", "Intel"),
    ("overlap", " SG_ ClampForce_Measured : 16|16@1+", " SG_ ClampForce_Measured : 10|16@1+", "not a valid DBC"),
    ("outside frame", " SG_ ClampForce_Measured : 16|16@1+", " SG_ ClampForce_Measured : 24|16@1+", "not a valid DBC"),
    ("crc moved", " SG_ BrakeRequest_CRC : 0|8@1+", " SG_ BrakeRequest_CRC : 24|8@1+", "CRC"),
    ("no data ids", 'BA_ "E2E_DataIDList" BO_ 256 "0x10 0x10 0x10 0x10 0x10 0x10 0x10 0x10 0x10 0x10 0x10 0x10 0x10 0x10 0x10 0x10";', "", "E2E_DataIDList"),
    ("short data ids", '"0x10 0x10 0x10 0x10 0x10 0x10 0x10 0x10 0x10 0x10 0x10 0x10 0x10 0x10 0x10 0x10"', '"0x10 0x10"', "16 bytes"),
    ("no cycle", 'BA_ "GenMsgCycleTime" BO_ 256 10;', "", "GenMsgCycleTime"),
    ("offset", "(1,0) [0|50000] \"N\" EMB_ECU\n\nBO_ 192", "(1,5) [0|50000] \"N\" EMB_ECU\n\nBO_ 192", "offset"),
    ("range not whole lsb", "(0.01,0) [-24|24]", "(0.01,0) [-24.005|24]", "whole number"),
    ("range too big", "(1,0) [0|50000] \"N\" EMB_ECU\n\nBO_ 192", "(1,0) [0|70000] \"N\" EMB_ECU\n\nBO_ 192", "does not fit"),
    ("extended id", "BO_ 256 VCU_BrakeRequest", "BO_ 2147483904 VCU_BrakeRequest", "11-bit"),
]


@pytest.mark.parametrize(("case", "old", "new", "needle"), CASES, ids=[c[0] for c in CASES])
def test_bad_dbc_is_one_line_input_error(tmp_path: Path, case: str, old: str | None, new: str | None, needle: str) -> None:
    if old is None:
        path = tmp_path / "garbage.dbc"
        path.write_text("this is not a DBC\n")
    else:
        path = variant(tmp_path, old, new)
    with pytest.raises(InputError) as err:
        load_contract(path)
    message = str(err.value)
    assert "\n" not in message
    assert str(path) in message
    assert needle in message


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="cannot read DBC"):
        load_contract(tmp_path / "nope.dbc")


def test_missing_contract_frame(tmp_path: Path) -> None:
    text = GOOD.replace("BO_ 384 ECU_Status: 8 EMB_ECU", "BO_ 384 ECU_Stat: 8 EMB_ECU")
    path = tmp_path / "renamed.dbc"
    path.write_text(text)
    contract = load_contract(path)
    with pytest.raises(InputError, match="no frame named ECU_Status"):
        contract.require()


HUGE = [
    (" SG_ ClampForce_Measured : 16|16@1+", " SG_ ClampForce_Measured : 16|4294967296@1+", "impossible on CAN"),
    (" SG_ ClampForce_Measured : 16|16@1+", " SG_ ClampForce_Measured : 1099511627776|16@1+", "impossible on CAN"),
    ("BO_ 176 CORNER_ClampForce: 4", "BO_ 176 CORNER_ClampForce: 4294967296", "impossible on CAN"),
]


@pytest.mark.parametrize(("old", "new", "needle"), HUGE)
def test_unbounded_fields_are_refused_before_parsing(tmp_path: Path, old: str, new: str, needle: str) -> None:
    """cantools would try to allocate such a field (GBs); the prescan stops it first.
    Tested on the prescan alone so a regression cannot exhaust the machine."""
    from firmware_model.dbc_parse import prescan

    path = variant(tmp_path, old, new)
    with pytest.raises(InputError, match=needle):
        prescan(str(path), 1)


def test_huge_file_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "big.dbc"
    path.write_text(GOOD + "CM_ \"" + "x" * 1_000_000 + "\";\n")
    with pytest.raises(InputError, match="larger than"):
        load_contract(path)


@pytest.mark.parametrize(("old", "new", "needle"), [
    ("(0.01,0) [-24|24]", "(0.01,0) [-24|1e309]", "finite"),
    ('BA_ "GenMsgCycleTime" BO_ 256 10;', 'BA_ "GenMsgCycleTime" BO_ 256 1099511627776;', "GenMsgCycleTime"),
    ('BA_ "Baudrate" 500000;', 'BA_ "Baudrate" 2000000;', "Baudrate"),
])
def test_non_finite_and_absurd_numbers(tmp_path: Path, old: str, new: str, needle: str) -> None:
    with pytest.raises(InputError, match=needle):
        load_contract(variant(tmp_path, old, new))
