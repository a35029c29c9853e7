"""hil.logs.reader: every python-can format reads back; bad logs are one-line InputErrors."""

from __future__ import annotations

from pathlib import Path

import can
import pytest

from firmware_model.errors import InputError
from hil.logs.reader import LOG_FORMATS, read_log

SUFFIXES = sorted(LOG_FORMATS)


def _messages(n: int = 400) -> list[can.Message]:
    return [
        can.Message(
            timestamp=1_700_000_000.0 + 0.001 * i,
            arbitration_id=(0x0A0, 0x0B0, 0x7FF)[i % 3],
            is_extended_id=False,
            data=bytes([(i * 7) % 256, i % 256, 0x55, 0xAA]),
        )
        for i in range(n)
    ]


def _write(path: Path, msgs: list[can.Message]) -> Path:
    with can.Logger(str(path)) as logger:
        for msg in msgs:
            logger.on_message_received(msg)
    return path


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_every_format_written_by_python_can_reads_back(tmp_path: Path, suffix: str) -> None:
    msgs = _messages()
    log = read_log(_write(tmp_path / f"run{suffix}", msgs))
    assert len(log.frames) == len(msgs)
    for got, want in zip(log.frames, msgs, strict=True):
        assert (got.arbitration_id, got.data, got.is_extended_id) == (
            want.arbitration_id,
            bytes(want.data),
            False,
        )
    # times relative to the first frame, whatever the format stores (ASC: relative)
    assert log.frames[0].time_s == 0.0
    assert log.frames[-1].time_s == pytest.approx(0.399, abs=2e-6)
    assert [f.index for f in log.frames] == list(range(len(msgs)))


def test_unknown_suffix_is_an_input_error(tmp_path: Path) -> None:
    path = tmp_path / "run.xyz"
    path.write_text("x\n")
    with pytest.raises(InputError, match=r"run\.xyz: unknown log format '\.xyz'"):
        read_log(path)


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_empty_file_is_an_input_error(tmp_path: Path, suffix: str) -> None:
    path = tmp_path / f"empty{suffix}"
    path.write_bytes(b"")
    with pytest.raises(InputError, match=r"byte 0: empty log"):
        read_log(path)


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_log_without_frames_is_an_input_error(tmp_path: Path, suffix: str) -> None:
    path = _write(tmp_path / f"none{suffix}", [])
    if path.stat().st_size == 0:  # candump writes nothing at all for no frames
        pytest.raises(InputError, read_log, path)
        return
    with pytest.raises(InputError, match=r"(line|byte|row) \d+: empty log: no CAN frame"):
        read_log(path)


@pytest.mark.parametrize("suffix", [s for s in SUFFIXES if LOG_FORMATS[s].text])
def test_text_log_cut_mid_line_is_truncated_with_line_number(tmp_path: Path, suffix: str) -> None:
    path = _write(tmp_path / f"cut{suffix}", _messages())
    lines = path.read_bytes().splitlines(keepends=True)
    last_frame = -2 if suffix == ".asc" else -1  # ASC ends with "End TriggerBlock"
    cut = b"".join(lines[:last_frame]) + lines[last_frame][:20]  # a writer killed mid-line
    path.write_bytes(cut)
    n_lines = cut.count(b"\n") + 1
    with pytest.raises(InputError) as err:
        read_log(path)
    message = str(err.value)
    assert f"line {n_lines}: truncated log" in message and "\n" not in message


def test_blf_cut_anywhere_is_truncated_with_byte_offset(tmp_path: Path) -> None:
    path = _write(tmp_path / "cut.blf", _messages(3000))
    raw = path.read_bytes()
    for cut in (150, len(raw) // 2, len(raw) - 3):
        path.write_bytes(raw[:cut])
        with pytest.raises(InputError, match=r"cut\.blf: byte \d+: truncated log"):
            read_log(path)


def test_blf_never_finalised_reads_complete_containers_and_says_so(tmp_path: Path) -> None:
    # a writer killed before stop(): header still says "144 bytes", containers complete
    path = tmp_path / "killed.blf"
    writer = can.BLFWriter(str(path), max_container_size=4096)
    for msg in _messages(2000):
        writer.on_message_received(msg)
    writer._flush()  # the containers written so far reach the file, no header update
    writer.file.flush()
    raw = path.read_bytes()
    writer.stop()
    path.write_bytes(raw)
    log = read_log(path)
    assert len(log.frames) == 2000
    assert any("never finalised" in note for note in log.notes)


@pytest.mark.parametrize(
    ("suffix", "old", "new", "what"),
    [
        (".asc", b" Rx   d 4 ", b" Rx   d 4 ZZ ", "corrupt asc log"),
        (".log", b"#", b"#G", "corrupt candump log"),
        (".csv", b",4,", b",9,", "data bytes for DLC 9"),
        (".trc", b" Rx -  4 ", b" Rx -  4 QQ ", "corrupt trc log"),
    ],
)
def test_corrupt_text_line_names_its_line(
    tmp_path: Path, suffix: str, old: bytes, new: bytes, what: str
) -> None:
    path = _write(tmp_path / f"bad{suffix}", _messages(50))
    raw = path.read_bytes()
    lines = raw.splitlines(keepends=True)
    target = next(i for i, line in enumerate(lines) if old in line and i > len(lines) // 2)
    lines[target] = lines[target].replace(old, new, 1)
    path.write_bytes(b"".join(lines))
    with pytest.raises(InputError) as err:
        read_log(path)
    assert f"line {target + 1}:" in str(err.value) and what in str(err.value)


def test_corrupt_blf_container_names_its_byte(tmp_path: Path) -> None:
    path = _write(tmp_path / "bad.blf", _messages(3000))
    raw = bytearray(path.read_bytes())
    raw[len(raw) // 2] ^= 0xFF
    path.write_bytes(bytes(raw))
    with pytest.raises(InputError, match=r"bad\.blf: byte \d+: corrupt blf log"):
        read_log(path)


def test_timestamp_going_back_is_corrupt(tmp_path: Path) -> None:
    path = tmp_path / "back.log"
    path.write_text("(1.000000) can0 0A0#00112233\n(0.500000) can0 0A0#00112233\n")
    with pytest.raises(InputError, match=r"back\.log: line 2: .*goes back"):
        read_log(path)


def test_nul_bytes_in_a_text_log_are_corrupt(tmp_path: Path) -> None:
    path = tmp_path / "nul.log"
    path.write_bytes(b"(1.000000) can0 0A0#00112233\n\x00\x00\x00\n")
    with pytest.raises(InputError, match=r"nul\.log: line 2: corrupt log: NUL byte"):
        read_log(path)


def test_asc_of_a_killed_run_reads_to_its_last_complete_line(tmp_path: Path) -> None:
    path = _write(tmp_path / "killed.asc", _messages(100))
    lines = path.read_bytes().splitlines(keepends=True)
    assert lines[-1].strip().lower() == b"end triggerblock"
    path.write_bytes(b"".join(lines[:-1]))  # a writer killed after a complete frame line
    log = read_log(path)
    assert len(log.frames) == 100
    assert any("End TriggerBlock" in note for note in log.notes)
