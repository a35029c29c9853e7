"""Fuzzing the strict log reader: any file -> CanLog or a one-line InputError.

Base logs are written by python-can's own writers (one per suffix the reader knows),
then cut, overwritten, spliced and bit-flipped by hypothesis.
"""

from __future__ import annotations

from pathlib import Path

import can
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from firmware_model.errors import InputError
from hil.logs.reader import LOG_FORMATS, CanLog, read_log

FUZZ = settings(
    max_examples=500,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)

WRITERS = {
    ".asc": can.ASCWriter,
    ".blf": can.BLFWriter,
    ".log": can.CanutilsLogWriter,
    ".trc": can.TRCWriter,
    ".csv": can.CSVWriter,
}


def _frames() -> list[can.Message]:
    out = []
    for i in range(24):
        ident, dlc = [(0x0A0, 4), (0x0B0, 4), (0x0C0, 8), (0x100, 4), (0x180, 8)][i % 5]
        out.append(
            can.Message(
                timestamp=1_700_000_000.0 + i * 0.001,
                arbitration_id=ident,
                is_extended_id=False,
                data=bytes((i * 37 + k) & 0xFF for k in range(dlc)),
                channel=0,
            )
        )
    return out


@pytest.fixture(scope="module")
def base_logs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, bytes]:
    folder = tmp_path_factory.mktemp("logs")
    logs = {}
    for suffix, writer_cls in WRITERS.items():
        path = folder / f"base{suffix}"
        writer = writer_cls(path)
        for msg in _frames():
            writer.on_message_received(msg)
        writer.stop()
        logs[suffix] = path.read_bytes()
    return logs


@pytest.fixture(scope="module")
def fuzz_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("fuzz_logs")


def test_base_logs_read_back_completely(base_logs: dict[str, bytes], fuzz_dir: Path) -> None:
    assert set(base_logs) == set(LOG_FORMATS)  # every registered format is fuzzed
    for suffix, content in base_logs.items():
        path = fuzz_dir / f"ok{suffix}"
        path.write_bytes(content)
        log = read_log(path)
        assert len(log.frames) == 24, suffix


@st.composite
def mutation(draw: st.DrawFn, content: bytes) -> bytes:
    data = bytearray(content)
    for _ in range(draw(st.integers(1, 4))):
        op = draw(st.sampled_from(["cut", "flip", "overwrite", "insert", "delete", "dup_line"]))
        pos = draw(st.integers(0, max(0, len(data) - 1)))
        if op == "cut":
            del data[pos:]
        elif op == "flip" and data:
            data[pos] ^= 1 << draw(st.integers(0, 7))
        elif op == "overwrite":
            chunk = draw(st.binary(min_size=1, max_size=8))
            data[pos : pos + len(chunk)] = chunk
        elif op == "insert":
            data[pos:pos] = draw(st.one_of(st.binary(max_size=12), st.sampled_from(
                [b"\n", b" ", b"\r\n", b"x", b"-1", b"ffff", b"1e999", b"nan", b"\x00", b"Rx", b"d 8"])))
        elif op == "delete":
            del data[pos : pos + draw(st.integers(1, 40))]
        elif op == "dup_line":
            end = data.find(b"\n", pos)
            if end > 0:
                start = data.rfind(b"\n", 0, pos) + 1
                data[start:start] = data[start : end + 1]
    return bytes(data)


def _check(path: Path) -> None:
    try:
        log = read_log(path)
    except InputError as err:
        message = str(err)
        assert message and "\n" not in message, message
        assert message.startswith(str(path)), message
        return
    assert isinstance(log, CanLog) and log.frames
    times = [f.time_s for f in log.frames]
    assert times == sorted(times) and times[0] == 0.0


@pytest.mark.parametrize("suffix", sorted(WRITERS))
def test_mutated_log_reads_or_is_rejected_in_one_line(
    suffix: str, base_logs: dict[str, bytes], fuzz_dir: Path
) -> None:
    @FUZZ
    @given(content=mutation(base_logs[suffix]))
    def prop(content: bytes) -> None:
        path = fuzz_dir / f"mut{suffix}"
        path.write_bytes(content)
        _check(path)

    prop()


@settings(FUZZ, max_examples=300)
@given(content=st.binary(max_size=200), suffix=st.sampled_from(sorted(WRITERS)))
def test_random_bytes_as_log_read_or_rejected_in_one_line(fuzz_dir: Path, content: bytes, suffix: str) -> None:
    path = fuzz_dir / f"rand{suffix}"
    path.write_bytes(content)
    _check(path)
