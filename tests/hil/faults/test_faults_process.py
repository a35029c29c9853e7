"""Process faults on a real `emb-hil run`: kill -9 a node or the bus server mid-brake.

Each test starts ``emb-hil run --mode realtime`` (three node processes on the default
emb-mesh bus, and again on python-can-remote with its server on 127.0.0.1), waits until the brake is applied (the ASC
log, flushed per frame, holds 400 ms of frames), SIGKILLs one process and then
checks, from the log the run recorded, what the survivors did, cycle by cycle:

* plant killed -> the ECU goes to FAULT exactly 3 of its cycles (the sensor timeout)
  after its last valid CORNER_ClampForce (its own account in the run summary); on the
  bus its voltage frames after the last logged force frame go to 0 V / DriveEnable 0
  within those 3 cycles plus one of delivery skew, and ECU_Status says FAULT;
* ECU killed -> the corner's MotorState reports the driver WATCHDOG (0 V) within its
  watchdog time (3 corner cycles) plus one MotorState period (10 ms);
* bus server killed -> the run reports it, exits 1, the log stays readable.

And always: the run exits 1 naming what died, the log reads back without error, and no
process of the run is left.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest

from firmware_model.com_contract import DriverStatus, EcuState, load_contract
from firmware_model.ecu_config import EcuConfig
from hil.logs.reader import read_log
from hil.run.loop import AFTER_FAILURE_S
from firmware_model.corner_com import CornerComConfig

EMB_HIL = [sys.executable, "-m", "hil.cli"]
ID_VOLTAGE, ID_FORCE, ID_MOTOR, ID_STATUS = 0x0A0, 0x0B0, 0x0C0, 0x180
MID_BRAKE_FORCE_FRAMES = 400  # 0.4 s: the 10 kN step (from 0.1 s) has settled
START_TIMEOUT_S = 120.0


def _count_force_lines(log: Path) -> int:
    try:
        text = log.read_text(errors="replace")
    except FileNotFoundError:
        return 0
    return sum(1 for line in text.splitlines() if " B0 " in line and " Rx " in line)


def _ecu_is_driving(log: Path) -> bool:
    """True when the newest ECU_VoltageCmd in the ASC log has DriveEnable 1 and a voltage.

    A realtime run on a loaded machine can be in a FAULT episode (bus latency tripping
    the 3-cycle sensor timeout) at any moment; the kill must land while the ECU drives,
    or there is no reaction to observe. DriveEnable is bit 12 (byte 1, bit 4), the
    voltage bytes 2-3 (docs/contract.md).
    """
    try:
        lines = log.read_text(errors="replace").splitlines()
    except FileNotFoundError:
        return False
    for line in reversed(lines[:-1]):  # the last line may still be being written
        if " A0 " in line and " Rx " in line:
            fields = line.split()
            data = [int(b, 16) for b in fields[fields.index("d") + 2 :][:4]]
            return len(data) == 4 and bool(data[1] & 0x10) and (data[2] | data[3]) != 0
    return False


def _run_and_kill(tmp_path: Path, victim: str, bus: str = "emb-mesh"
                  ) -> tuple[subprocess.CompletedProcess, Path, list[int]]:
    """Start a realtime run on ``bus``, SIGKILL ``victim`` (plant, ecu or server) mid-brake."""
    log = tmp_path / "run.asc"
    cmd = [*EMB_HIL, "run", "--mode", "realtime", "--scenario", "paper-fig7", "--duration", "5",
           "--log", str(log), "--json", str(tmp_path / "run.json"), "--quiet", "--bus", bus]
    proc = subprocess.Popen(cmd, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    family: list[int] = []
    try:
        deadline = time.monotonic() + START_TIMEOUT_S
        while _count_force_lines(log) < MID_BRAKE_FORCE_FRAMES or not _ecu_is_driving(log):
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "run did not reach mid-brake with the ECU driving"
            time.sleep(0.02)
        children = psutil.Process(proc.pid).children(recursive=True)
        family = [c.pid for c in children]
        target = None
        for child in children:
            cmdline = child.cmdline()
            if victim == "server" and "can_remote" in cmdline:
                target = child
            elif "hil.nodes.main" in cmdline and victim in cmdline:
                target = child
        assert target is not None, [c.cmdline() for c in children]
        os.kill(target.pid, signal.SIGKILL)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:  # never leave the run behind, even on a failed assert
            proc.send_signal(signal.SIGTERM)
            proc.wait(30)
    return subprocess.CompletedProcess(cmd, proc.returncode, out, err), log, family


def _assert_nothing_left(family: list[int]) -> None:
    deadline = time.monotonic() + 10
    alive = [p for p in family if psutil.pid_exists(p) and psutil.Process(p).status() != psutil.STATUS_ZOMBIE]
    while alive and time.monotonic() < deadline:
        time.sleep(0.1)
        alive = [p for p in alive if psutil.pid_exists(p) and psutil.Process(p).status() != psutil.STATUS_ZOMBIE]
    assert not alive, f"left behind: {alive}"


def _frames(log: Path) -> list:
    frames = read_log(log).frames  # raises on a truncated or corrupt log
    assert frames
    return list(frames)


BUSES = ("emb-mesh", "remote")


@pytest.mark.timeout(200)
@pytest.mark.parametrize("bus", BUSES)
def test_kill_plant_mid_brake_ecu_drives_zero_volt_within_sensor_timeout(tmp_path: Path, bus: str) -> None:
    result, log, family = _run_and_kill(tmp_path, "plant", bus)
    assert result.returncode == 1, result.stderr
    assert "node plant" in result.stderr and "SIGKILL" in result.stderr  # says what happened
    _assert_nothing_left(family)
    frames = _frames(log)
    contract = load_contract()
    volt, status = contract.frame("ECU_VoltageCmd"), contract.frame("ECU_Status")
    last_force = max(i for i, f in enumerate(frames) if f.arbitration_id == ID_FORCE)
    before = [volt.unpack(f.data) for f in frames[:last_force] if f.arbitration_id == ID_VOLTAGE]
    assert before[-1]["VoltageCmd_DriveEnable"] == 1 and before[-1]["VoltageCmd_MotorVoltage"] != 0
    after = [volt.unpack(f.data) for f in frames[last_force + 1 :] if f.arbitration_id == ID_VOLTAGE]
    assert len(after) >= EcuConfig().force_timeout_cycles + 1, "ECU stopped too early to observe"
    first_safe = next(i for i, v in enumerate(after) if v["VoltageCmd_DriveEnable"] == 0)
    assert all(v["VoltageCmd_MotorVoltage"] == 0 and v["VoltageCmd_DriveEnable"] == 0 for v in after[first_safe:])
    # The reaction in the ECU's own cycles, exact: its last cycle with a valid
    # CORNER_ClampForce is m; cycles m+1.. have none; FAULT (0 V) in cycle m+3.
    timeout = EcuConfig().force_timeout_cycles
    ecu = json.loads((tmp_path / "run.json").read_text())["nodes"]["ecu"]
    last_valid = ecu["last_valid_cycle"]["CORNER_ClampForce"]
    fault_at = ecu["state_history"][-1]
    assert fault_at["state"] == "FAULT", ecu["state_history"][-5:]
    assert fault_at["cycle"] - last_valid == timeout
    # Seen on the bus: the recorder and the ECU get each frame from the relay one after
    # the other, so the last force frame can sit in the log up to one ECU cycle before
    # the ECU had it (seen on CI: after[4]); the ECU-side count above is the exact one.
    assert first_safe <= timeout + 1
    print(f"\nplant killed: FAULT in ECU cycle {fault_at['cycle']} = last valid force frame "
          f"+{timeout}; first 0 V frame on the bus = +{first_safe} frames after the last force frame")
    states = [status.unpack(f.data)["Status_EcuState"] for f in frames[last_force + 1 :] if f.arbitration_id == ID_STATUS]
    assert EcuState.FAULT in states


@pytest.mark.timeout(200)
@pytest.mark.parametrize("bus", BUSES)
def test_kill_ecu_mid_brake_corner_watchdog_cuts_the_motor(tmp_path: Path, bus: str) -> None:
    result, log, family = _run_and_kill(tmp_path, "ecu", bus)
    assert result.returncode == 1, result.stderr
    assert "ecu" in result.stderr
    _assert_nothing_left(family)
    frames = _frames(log)
    motor = load_contract().frame("CORNER_MotorState")
    last_volt = max(i for i, f in enumerate(frames) if f.arbitration_id == ID_VOLTAGE)
    after = frames[last_volt + 1 :]
    corner_cycles = 0
    watchdog_at = None
    for f in after:
        if f.arbitration_id == ID_FORCE:
            corner_cycles += 1  # one ClampForce per corner cycle
        elif f.arbitration_id == ID_MOTOR and motor.unpack(f.data)["MotorState_DriverStatus"] == DriverStatus.WATCHDOG:
            watchdog_at = corner_cycles
            break
    assert watchdog_at is not None, "the corner never reported its watchdog"
    # the run recorded the corner's reaction for AFTER_FAILURE_S after it saw the death
    recorded_after_s = frames[-1].timestamp_s - frames[last_volt].timestamp_s
    assert recorded_after_s >= 0.8 * AFTER_FAILURE_S, recorded_after_s
    print(f"\nECU killed: WATCHDOG reported {watchdog_at} corner cycles after the last voltage frame")
    # WATCHDOG (0 V) from the 3rd cycle without a command; MotorState reports every 10
    assert watchdog_at <= CornerComConfig().watchdog_cycles + CornerComConfig().motor_state_period_cycles


@pytest.mark.timeout(200)
def test_kill_bus_server_every_node_exits_and_the_run_reports_it(tmp_path: Path) -> None:
    result, log, family = _run_and_kill(tmp_path, "server", "remote")  # the mesh has none
    assert result.returncode == 1, result.stderr
    # the run says what happened: its own recorder or a node (exit code 3 = bus lost)
    # notices first, whichever reads the closed socket first
    noticed = ("bus lost" in result.stderr) or ("exit code 3" in result.stderr)
    assert noticed and "Socket closed" in result.stderr, result.stderr
    _assert_nothing_left(family)
    assert len(_frames(log)) >= MID_BRAKE_FORCE_FRAMES  # log closed and readable
    summary = json.loads((tmp_path / "run.json").read_text())
    assert "Socket closed" in summary["error"]
    for role in ("plant", "ecu", "vcu"):  # each node ran its cleanup (stats written on exit)
        assert summary["nodes"][role]["sent"], role
