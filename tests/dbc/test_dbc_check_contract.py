"""`emb-hil dbc check` refuses a broken contract: one line naming the file, frame and problem.

Every case is a real DBC file: dbc/emb.dbc copied to tmp_path with its text edited,
checked by the real command as a subprocess (exit 2, one stderr line, no traceback)
and parsed by the real cantools.
"""

from __future__ import annotations

import logging
import subprocess
import sys
from pathlib import Path

import cantools
import pytest

from firmware_model.com_contract import DEFAULT_DBC_PATH, load_contract, printable
from firmware_model.errors import InputError

EMB_HIL = Path(sys.executable).with_name("emb-hil")
GOOD = DEFAULT_DBC_PATH.read_text(encoding="cp1252")
VCU_IDS = '"0x10 0x10 0x10 0x10 0x10 0x10 0x10 0x10 0x10 0x10 0x10 0x10 0x10 0x10 0x10 0x10"'


def _variant(tmp_path: Path, *edits: tuple[str, str], name: str = "variant.dbc") -> Path:
    text = GOOD
    for old, new in edits:
        assert old in text, old
        text = text.replace(old, new, 1)
    path = tmp_path / name
    path.write_bytes(text.encode("cp1252"))  # cantools reads DBC files as cp1252
    return path


def _check(path: Path) -> subprocess.CompletedProcess:
    return subprocess.run([str(EMB_HIL), "dbc", "check", str(path)], check=False, capture_output=True, text=True,
                          encoding="utf-8", errors="surrogateescape", timeout=120)


def _refused(path: Path, *needles: str) -> str:
    proc = _check(path)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert proc.stdout == ""
    lines = proc.stderr.splitlines()
    assert len(lines) == 1, proc.stderr   # no cantools warning, no traceback
    line = lines[0]
    assert line.startswith(f"emb-hil: error: {printable(path)}: "), line
    assert all(ch.isprintable() for ch in line), line
    for needle in needles:
        assert needle in line, line
    return line


def test_the_unedited_copy_passes(tmp_path):
    proc = _check(_variant(tmp_path))
    assert proc.returncode == 0, proc.stderr
    assert "OK: 5 frames" in proc.stdout and proc.stderr == ""


def test_cantools_strict_mode_only_warns_on_a_duplicate_id(tmp_path, caplog):
    """Why the loader checks after cantools: strict mode keeps both frames, logs a
    warning and shadows one of them in its ID lookup."""
    path = _variant(tmp_path, ("BO_ 256 VCU_BrakeRequest", "BO_ 176 VCU_BrakeRequest"))
    with caplog.at_level(logging.WARNING, logger="cantools"):
        db = cantools.database.load_file(path, database_format="dbc", strict=True)
    assert [m.frame_id for m in db.messages].count(0xB0) == 2
    assert db.get_message_by_frame_id(0xB0).name == "VCU_BrakeRequest"
    assert any("Overwriting message" in r.getMessage() for r in caplog.records)
    with pytest.raises(InputError, match="CORNER_ClampForce and VCU_BrakeRequest have the same ID 0x0b0"):
        load_contract(path)


CASES = [
    ("duplicate id", [("BO_ 256 VCU_BrakeRequest", "BO_ 176 VCU_BrakeRequest")],
     ["frames CORNER_ClampForce and VCU_BrakeRequest have the same ID 0x0b0"]),
    ("duplicate name", [("BO_ 256 VCU_BrakeRequest", "BO_ 256 CORNER_ClampForce")],
     ["frame name CORNER_ClampForce is defined twice", "0x0b0", "0x100"]),
    ("overlapping signals", [(" SG_ ClampForce_Measured : 16|16@1+", " SG_ ClampForce_Measured : 10|16@1+")],
     ["ClampForce_Measured and ClampForce_Counter are overlapping", "CORNER_ClampForce"]),
    ("signal beyond the DLC", [("BO_ 176 CORNER_ClampForce: 4", "BO_ 176 CORNER_ClampForce: 3")],
     ["ClampForce_Measured does not fit", "CORNER_ClampForce"]),
    ("signal beyond an 8-byte frame", [(" SG_ Status_ForceRequest : 48|16@1+", " SG_ Status_ForceRequest : 56|16@1+")],
     ["Status_ForceRequest does not fit", "ECU_Status"]),
    ("DLC vs E2E length (CRC comment)", [("BO_ 176 CORNER_ClampForce: 4", "BO_ 176 CORNER_ClampForce: 8")],
     ["CORNER_ClampForce: DLC 8", "ClampForce_CRC", "bytes 1..3"]),
    ("DLC vs E2E length (E2E_DataLength)",
     [('BA_DEF_ BO_  "E2E_DataIDList" STRING ;',
       'BA_DEF_ BO_  "E2E_DataIDList" STRING ;\nBA_DEF_ BO_  "E2E_DataLength" INT 0 64;'),
      ('BA_ "E2E_Profile" BO_ 192 "P02";', 'BA_ "E2E_Profile" BO_ 192 "P02";\nBA_ "E2E_DataLength" BO_ 192 32;')],
     ["CORNER_MotorState: DLC 8 but E2E_DataLength 32 bits"]),
    ("cycle time 0", [('BA_ "GenMsgCycleTime" BO_ 256 10;', 'BA_ "GenMsgCycleTime" BO_ 256 0;')],
     ["VCU_BrakeRequest: GenMsgCycleTime 0 ms is not positive"]),
    ("cycle time missing", [('BA_ "GenMsgCycleTime" BO_ 256 10;', "")],
     ["VCU_BrakeRequest: GenMsgCycleTime missing"]),
    ("cycle time not whole ms", [('BA_ "GenMsgCycleTime" BO_ 256 10;', 'BA_ "GenMsgCycleTime" BO_ 256 2.5;')],
     ["GenMsgCycleTime 2.5 ms (frame ID 256) is not a multiple of the 1 ms ECU task"]),
    ("10 ms frame vs the task cycle",
     [('BA_ "GenMsgCycleTime" BO_ 160 1;', 'BA_ "GenMsgCycleTime" BO_ 160 4;'),
      ('BA_ "GenMsgCycleTime" BO_ 176 1;', 'BA_ "GenMsgCycleTime" BO_ 176 4;')],
     ["CORNER_MotorState: GenMsgCycleTime 10 ms is not a multiple of the ECU_VoltageCmd cycle (4 ms"]),
    ("E2E profile", [('BA_ "E2E_Profile" BO_ 256 "P02";', 'BA_ "E2E_Profile" BO_ 256 "P01";')],
     ["VCU_BrakeRequest: E2E_Profile is 'P01'"]),
]


@pytest.mark.parametrize(("case", "edits", "needles"), CASES, ids=[c[0] for c in CASES])
def test_a_broken_contract_is_one_line_exit_2(tmp_path, case, edits, needles):
    _refused(_variant(tmp_path, *edits), *needles)


def test_control_bytes_of_the_file_are_printed_escaped(tmp_path):
    line = _refused(_variant(tmp_path, ("BO_ 176 CORNER_ClampForce: 4",
                                        "BO_ 176 CORNER_Clamp\x1b[31mForce\x07: 4")),
                    "not a valid DBC", "Invalid syntax")
    assert "\\x1b[31mForce\\x07" in line


def test_an_attribute_string_with_an_escape_sequence_is_printed_escaped(tmp_path):
    line = _refused(_variant(tmp_path, ('BA_ "E2E_Profile" BO_ 384 "P02";',
                                        'BA_ "E2E_Profile" BO_ 384 "\x1b]0;title\x07\x1b[2J\x7f";')),
                    "ECU_Status: E2E_Profile")
    assert "'\\x1b]0;title\\x07\\x1b[2J\\x7f'" in line


def test_a_file_name_with_control_characters_is_printed_escaped(tmp_path):
    path = _variant(tmp_path, ("BO_ 256 VCU_BrakeRequest", "BO_ 176 VCU_BrakeRequest"),
                    name="evil\x1b[31m\r.dbc")
    line = _refused(path, "have the same ID")
    assert "evil\\x1b[31m\\r.dbc" in line


def test_printable_escapes_every_non_printable_and_bounds_the_length():
    assert printable("ok name_1 [0|255] \"V\"") == "ok name_1 [0|255] \"V\""
    assert printable("a\x00b\x1bc\x7fd\x9be\u202ef\u2028g\th\ni") == \
        "a\\x00b\\x1bc\\x7fd\\x9be\\u202ef\\u2028g\\th\\ni"
    assert len(printable("x" * 10_000)) == 240 and printable("x" * 10_000).endswith("...")
