"""Two runs never silently share a bus: a second `emb-hil run` on a channel in use is
refused (exit 2, naming the first), and a second sender of a contract frame fails the
run (exit 1, the conflict named). Real processes on a real emb-mesh directory."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import can
from firmware_model.com_contract import ECU_VOLTAGE_CMD, frame_id
from hil.bus.managed import RUN_LOCK_NAME
from hil.process.leftovers import pid_alive

REPO = Path(__file__).resolve().parents[3]
ID_VOLTAGE = frame_id(ECU_VOLTAGE_CMD)
LONG_S = "30"  # a lockstep run this long outlives every test below (each ends it early)


def emb_hil(*args: str, timeout: float = 120.0) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "hil.cli", *args], check=False,
                          capture_output=True, text=True, timeout=timeout, cwd=REPO)


def _start_run(chan: Path, *extra: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "hil.cli", "run", "--scenario", "step", "--duration", LONG_S,
         "--channel", str(chan), "--quiet", *extra],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO)


def _wait_running(run: subprocess.Popen, chan: Path, timeout_s: float = 60.0) -> None:
    """Until the run holds its lock and the loop is on the bus (ECU_VoltageCmd seen)."""
    deadline = time.monotonic() + timeout_s
    while not (chan / RUN_LOCK_NAME).exists():
        assert run.poll() is None, run.communicate()[1]
        assert time.monotonic() < deadline, "the run never took its channel"
        time.sleep(0.05)
    with can.Bus(interface="emb-mesh", channel=str(chan),
                 can_filters=[{"can_id": ID_VOLTAGE, "can_mask": 0x7FF}]) as probe:
        while True:
            assert run.poll() is None, run.communicate()[1]
            assert time.monotonic() < deadline, "the run's loop never started"
            msg = probe.recv(0.2)
            if msg is not None and msg.arbitration_id == ID_VOLTAGE:
                return


def _stop(run: subprocess.Popen) -> tuple[int, str]:
    if run.poll() is None:
        run.send_signal(signal.SIGTERM)
    try:
        _, err = run.communicate(timeout=60)
    finally:
        if run.poll() is None:
            run.kill()
            run.wait(10)
    return run.returncode, err


@pytest.fixture()
def chan(tmp_path):
    path = tmp_path / "chan"
    path.mkdir()
    (path / "keep.txt").write_text("a user's file\n")
    return path


def test_a_second_run_is_refused_naming_the_first_while_a_logger_joins(chan):
    first = _start_run(chan)
    try:
        _wait_running(first, chan)
        second = emb_hil("run", "--scenario", "step", "--duration", "0.1", "--channel",
                         str(chan), timeout=60)
        assert second.returncode == 2
        line = second.stderr.strip()
        assert "\n" not in line and "Traceback" not in line
        assert f"in use by emb-hil run pid {first.pid} started 20" in line
        with can.Bus(interface="emb-mesh", channel=str(chan)) as logger:  # python-can's way
            seen: set[int] = set()
            deadline = time.monotonic() + 10
            while ID_VOLTAGE not in seen and time.monotonic() < deadline:
                msg = logger.recv(0.5)
                if msg is not None:
                    seen.add(msg.arbitration_id)
            assert ID_VOLTAGE in seen
        assert first.poll() is None  # the logger joined: the run goes on
    finally:
        code, err = _stop(first)
    assert code == 143, err
    assert sorted(p.name for p in chan.iterdir()) == ["keep.txt"]


def test_the_stale_lock_of_a_killed_run_does_not_block(chan):
    killed = _start_run(chan)
    try:
        _wait_running(killed, chan)
    finally:
        killed.kill()
        killed.wait(10)
    assert (chan / RUN_LOCK_NAME).exists()  # left behind by kill -9
    deadline = time.monotonic() + 10  # its nodes die with it (PR_SET_PDEATHSIG)
    while any(pid_alive(int(p.name.split("-")[2])) for p in chan.glob("emb-mesh-*.sock")):
        assert time.monotonic() < deadline
        time.sleep(0.05)
    again = emb_hil("run", "--scenario", "step", "--duration", "0.1", "--channel", str(chan),
                    "--quiet", timeout=120)
    assert again.returncode == 0, again.stderr
    assert sorted(p.name for p in chan.iterdir()) == ["keep.txt"]


def test_a_second_sender_of_a_contract_frame_fails_the_run_naming_the_conflict(chan, tmp_path):
    summary = tmp_path / "summary.json"
    run = _start_run(chan, "--json", str(summary))
    try:
        _wait_running(run, chan)
        with can.Bus(interface="emb-mesh", channel=str(chan),
                     can_filters=[{"can_id": 0x7FF, "can_mask": 0x7FF}]) as tester:
            for _ in range(3):
                tester.send(can.Message(arbitration_id=ID_VOLTAGE, is_extended_id=False,
                                        data=bytes(8)))
            _, err = run.communicate(timeout=30)  # the run ends by itself
    finally:
        code, rest = _stop(run)
    assert code == 1, err + rest
    assert "bus conflict: ECU_VoltageCmd (0x0A0)" in err
    data = json.loads(summary.read_text())
    assert data["ok"] is False
    assert "bus conflict: ECU_VoltageCmd (0x0A0) sent by 2 nodes" in data["error"]
    assert str(os.getpid()) in data["error"]  # the tester's pid is named
    assert sorted(p.name for p in chan.iterdir()) == ["keep.txt"]


def test_the_recorder_knows_each_frames_sender_exactly(tmp_path):
    """One connection per node: two nodes sending one id are two senders, even of one
    process; a node that left still counts."""
    from hil.bus.mesh import MeshBus
    from hil.nodes.monitor import BusMonitor

    with MeshBus(tmp_path) as recorder:
        with MeshBus(tmp_path) as a, MeshBus(tmp_path) as b:
            for node, ident in ((a, ID_VOLTAGE), (b, ID_VOLTAGE), (a, 0x7F0)):
                node.send(can.Message(arbitration_id=ident, is_extended_id=False, data=bytes(8)))
            got = [recorder.recv(2.0) for _ in range(3)]
            assert all(m is not None for m in got)
        assert recorder.recv(0.2) is None  # both left
        senders = recorder.id_senders()
    assert senders == {ID_VOLTAGE: [os.getpid(), os.getpid()], 0x7F0: [os.getpid()]}
    monitor = BusMonitor()
    assert [c["name"] for c in monitor.check_senders(senders)] == ["ECU_VoltageCmd"]
    assert monitor.conflict_text().startswith("bus conflict: ECU_VoltageCmd (0x0A0) sent by 2")
    assert monitor.check_senders({ID_VOLTAGE: [1]}) == [] and monitor.conflict_text() is None


def test_a_file_named_like_the_run_lock_but_not_one_is_refused_and_kept(chan):
    (chan / RUN_LOCK_NAME).write_text("my own notes\n")
    proc = emb_hil("run", "--scenario", "step", "--duration", "0.1", "--channel", str(chan),
                   timeout=60)
    assert proc.returncode == 2 and "is not an emb-hil run lock" in proc.stderr
    assert "\n" not in proc.stderr.strip()
    assert (chan / RUN_LOCK_NAME).read_text() == "my own notes\n"
    assert sorted(p.name for p in chan.iterdir()) == sorted(["keep.txt", RUN_LOCK_NAME])
