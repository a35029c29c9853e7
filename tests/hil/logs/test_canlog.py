"""CAN logs by suffix: python-can LogReader reads back what was written."""

from __future__ import annotations

import os
import signal
import subprocess
import sys

import can
import pytest

from firmware_model.errors import InputError
from hil.logs.writer import FORMATS, CanLog, read_log


def _frames(n: int) -> list[can.Message]:
    return [
        can.Message(
            timestamp=1000.0 + i * 1e-3,
            arbitration_id=(0x0A0, 0x0B0, 0x100)[i % 3],
            data=bytes([i & 0xFF, 1, 2, 3]),
            is_extended_id=False,
        )
        for i in range(n)
    ]


@pytest.mark.parametrize("suffix", sorted(FORMATS))
def test_log_round_trips_ids_and_data(tmp_path, suffix):
    path = tmp_path / f"run{suffix}"
    sent = _frames(50)
    with CanLog(path) as log:
        for msg in sent:
            log.write(msg)
    got = list(read_log(path))
    assert [(m.arbitration_id, bytes(m.data), m.is_extended_id) for m in got] == [
        (m.arbitration_id, bytes(m.data), False) for m in sent
    ]


def test_unknown_suffix_is_input_error(tmp_path):
    with pytest.raises(InputError, match="unsupported suffix '.txt'"):
        CanLog(tmp_path / "x.txt")


def test_close_is_idempotent(tmp_path):
    log = CanLog(tmp_path / "x.blf")
    log.close()
    log.close()
    assert log.closed


def test_asc_is_readable_to_the_last_frame_after_kill_9(tmp_path):
    path = tmp_path / "killed.asc"
    script = (
        "import sys,time,can; from hil.logs.writer import CanLog\n"
        "log=CanLog(sys.argv[1])\n"
        "for i in range(200):\n"
        "    log.write(can.Message(timestamp=10+i*1e-3, arbitration_id=0x0A0, "
        "data=bytes([i%256,0,0,0]), is_extended_id=False))\n"
        "print('written', flush=True); time.sleep(60)\n"
    )
    proc = subprocess.Popen([sys.executable, "-c", script, str(path)], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "written"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=10)
    got = list(read_log(path))
    assert len(got) == 200 and got[-1].data[0] == 199
