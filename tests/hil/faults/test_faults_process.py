"""Process faults on a real `emb-hil run`: kill -9 a node or the bus server mid-brake.

Each test starts ``emb-hil run --mode realtime`` (three node processes on the default
emb-mesh bus, and again on python-can-remote with its server on 127.0.0.1), waits until
the brake is applied and the ECU drives it (the ASC log, flushed per frame, holds 400 ms
of frames, its newest ECU_VoltageCmd has DriveEnable 1 and a voltage, its newest
CORNER_ClampForce is at 90 % of the 10 kN request; for the bus server, whose checks do
not depend on the ECU, the 400 ms only), SIGKILLs one process and then checks, from the
log the run recorded, what the survivors did, cycle by cycle:

* plant killed -> the ECU goes to FAULT exactly 3 of its cycles (the sensor timeout)
  after its last valid CORNER_ClampForce (its own account in the run summary); on the
  bus its voltage frames after the last logged force frame go to 0 V / DriveEnable 0
  within those 3 cycles plus one of delivery skew, and ECU_Status says FAULT;
* ECU killed -> the corner's MotorState reports the driver WATCHDOG (0 V) within its
  watchdog time (3 corner cycles) plus one MotorState period (10 ms);
* bus server killed -> the run reports it, exits 1, the log stays readable.

A realtime run can be in a FAULT episode at any moment: a frame late by more than
half a period is a missing sample, three in a row are the sensor timeout, a late burst
is cut by the receive-rate check (by design, hil/run/loop.py). On python-can-remote on
two CPUs such episodes are common and can last seconds: every 10th cycle, when the
corner's MotorState, the VCU's request and ECU_Status cross the relay with the force
frame, that force frame usually reaches the ECU a cycle late, and each such cycle
restarts the 20 healthy cycles FAULT recovery needs. A kill during an episode shows no
reaction to the kill. So the test waits (bounded, in run time) for the ECU to drive
again, and an attempt whose precondition did not hold (the ECU not driving within the
wait; for the plant, the ECU not ACTIVE when the last force frame reached it) is
stopped and the run started afresh, up to ``ATTEMPTS`` times; each attempt is printed
with its reason. The checks themselves are the same on every bus.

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
from collections.abc import Callable
from pathlib import Path

import can
import psutil
import pytest

from firmware_model.com_contract import DriverStatus, EcuState, load_contract
from firmware_model.corner_com import CornerComConfig
from firmware_model.ecu_config import EcuConfig
from firmware_model.scaling import CLAMP_FORCE
from hil.logs.reader import read_log
from hil.run.recorder import AFTER_FAILURE_MAX_S, AFTER_FAILURE_S, _record_reaction
from hil.scenarios import get_scenario

EMB_HIL = [sys.executable, "-m", "hil.cli"]
ID_VOLTAGE, ID_FORCE, ID_MOTOR, ID_STATUS = 0x0A0, 0x0B0, 0x0C0, 0x180
SCENARIO = "paper-fig7"
MID_BRAKE_FORCE_FRAMES = 400  # 0.4 s: the 10 kN step (from 0.1 s) has settled
BRAKE_APPLIED_N = 0.9 * get_scenario(SCENARIO).level_n  # the newest force frame at the kill
# After mid-brake, wait this many more force frames (1 ms each) for the ECU to drive
# (a FAULT episode to end), then give the attempt up; the run lasts longer than that.
DRIVE_WAIT_FORCE_FRAMES = 3000
RUN_DURATION_S = (MID_BRAKE_FORCE_FRAMES + DRIVE_WAIT_FORCE_FRAMES) / 1000 + 2.0
ATTEMPTS = 6  # runs started at most, each with a fresh bus, nodes and log
# plant killed: the ECU ACTIVE for this many cycles up to its last valid force frame
# (then the voltage frames the log holds before that frame drive)
ACTIVE_BEFORE_KILL_CYCLES = 10
START_TIMEOUT_S = 120.0  # wall time from the start of a run to its first mid-brake check
POLL_S = 0.02
_CONTRACT = load_contract()
_VOLT = _CONTRACT.frame("ECU_VoltageCmd")
_FORCE = _CONTRACT.frame("CORNER_ClampForce")


class _LogTail:
    """Reads the ASC log the run writes as it grows (only the new complete lines each
    time: the test must not load a 2-CPU machine with re-reading the whole log)."""

    def __init__(self, log: Path) -> None:
        self.log = log
        self.offset = 0
        self.partial = b""
        self.force_frames = 0
        self.force_n: float | None = None  # newest CORNER_ClampForce, N
        self.voltage: dict[str, int] | None = None  # newest ECU_VoltageCmd, raw signals

    def update(self) -> None:
        try:
            with self.log.open("rb") as fh:
                fh.seek(self.offset)
                chunk = fh.read()
        except FileNotFoundError:
            return
        self.offset += len(chunk)
        lines = (self.partial + chunk).split(b"\n")
        self.partial = lines.pop()  # the last line may still be being written
        for line in lines:
            fields = line.split()
            # " 0.000453 1  B0   Rx   d 4 81 01 00 00": time, channel, id, Rx, d, dlc, data
            if len(fields) < 6 or fields[3] != b"Rx" or fields[4] != b"d":
                continue
            data = bytes(int(x, 16) for x in fields[6:])
            if fields[2] == b"B0":
                self.force_frames += 1
                self.force_n = CLAMP_FORCE.to_physical(_FORCE.unpack(data)["ClampForce_Measured"])
            elif fields[2] == b"A0":
                self.voltage = _VOLT.unpack(data)

    @property
    def ecu_driving(self) -> bool:
        """The newest ECU_VoltageCmd has DriveEnable 1 and a voltage."""
        v = self.voltage
        return v is not None and v["VoltageCmd_DriveEnable"] == 1 and v["VoltageCmd_MotorVoltage"] != 0

    def mid_brake(self, need_driving: bool = True) -> bool:
        """400 ms of frames and (``need_driving``) the ECU driving the applied brake."""
        return self.force_frames >= MID_BRAKE_FORCE_FRAMES and (not need_driving or (
            self.ecu_driving and self.force_n is not None and self.force_n >= BRAKE_APPLIED_N))


def _stop(proc: subprocess.Popen) -> None:
    """Never leave the run behind: SIGTERM (the run stops its nodes and its server)."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.communicate(timeout=30)  # reading its pipes: a full pipe would block its exit
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.communicate(timeout=10)


def _family(proc: subprocess.Popen) -> list[psutil.Process]:
    return psutil.Process(proc.pid).children(recursive=True)


def _attempt(run_dir: Path, victim: str, bus: str, need_driving: bool
             ) -> tuple[subprocess.CompletedProcess | None, list[int], str]:
    """One run: start it, wait for mid-brake, SIGKILL ``victim``. Returns the finished
    run (None if the ECU did not drive within the wait: the run was stopped), the PIDs
    of its processes and, for None, what the log showed instead."""
    run_dir.mkdir()
    log = run_dir / "run.asc"
    cmd = [*EMB_HIL, "run", "--mode", "realtime", "--scenario", SCENARIO,
           "--duration", f"{RUN_DURATION_S:g}", "--log", str(log), "--json", str(run_dir / "run.json"),
           "--quiet", "--bus", bus]
    proc = subprocess.Popen(cmd, cwd=run_dir, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    tail = _LogTail(log)
    family: list[int] = []
    try:
        deadline = time.monotonic() + START_TIMEOUT_S
        give_up_at = MID_BRAKE_FORCE_FRAMES + DRIVE_WAIT_FORCE_FRAMES
        while True:
            tail.update()
            if tail.mid_brake(need_driving):
                break
            assert proc.poll() is None, proc.communicate()  # the run must not end by itself
            if tail.force_frames >= give_up_at:
                family = [c.pid for c in _family(proc)]
                _stop(proc)
                v = tail.voltage or {}
                return None, family, (
                    f"ECU not driving the applied brake in {give_up_at} force frames: newest "
                    f"voltage frame DriveEnable {v.get('VoltageCmd_DriveEnable')} "
                    f"{v.get('VoltageCmd_MotorVoltage')} x 0.01 V, newest force {tail.force_n} N")
            assert tail.force_frames or time.monotonic() < deadline, "the run did not start"
            time.sleep(POLL_S)
        children = _family(proc)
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
        _stop(proc)  # on a failed assert too
    return subprocess.CompletedProcess(cmd, proc.returncode, out, err), family, ""


def _run_and_kill(tmp_path: Path, victim: str, bus: str = "emb-mesh",
                  usable: Callable[[Path], str] | None = None, need_driving: bool = True,
                  ) -> tuple[subprocess.CompletedProcess, Path, list[int]]:
    """Start a realtime run on ``bus``, SIGKILL ``victim`` (plant, ecu or server) mid-brake,
    the ECU driving (unless not ``need_driving``). ``usable(run_dir)`` says why a finished
    attempt cannot show the reaction ("" if it can). Returns the run, its directory
    (run.asc, run.json) and the PIDs of its processes; fails after ``ATTEMPTS`` attempts
    without a usable one."""
    reasons = []
    for n in range(1, ATTEMPTS + 1):
        run_dir = tmp_path / f"attempt{n}"
        result, family, why = _attempt(run_dir, victim, bus, need_driving)
        _assert_nothing_left(family)  # every attempt, given up or not
        if result is not None and usable is not None:
            why = usable(run_dir)
        print(f"\nattempt {n} ({bus}, kill {victim}): {why or 'used'}")
        if not why:
            return result, run_dir, family
        reasons.append(f"attempt {n}: {why}")
    pytest.fail(f"no attempt killed {victim} while the ECU drove: " + "; ".join(reasons))


def _alive(pid: int) -> bool:
    try:
        return psutil.Process(pid).status() != psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:  # gone between the listing and the look
        return False


def _assert_nothing_left(family: list[int]) -> None:
    deadline = time.monotonic() + 10
    alive = [p for p in family if _alive(p)]
    while alive and time.monotonic() < deadline:
        time.sleep(0.1)
        alive = [p for p in alive if _alive(p)]
    assert not alive, f"left behind: {alive}"


def _frames(log: Path) -> list:
    frames = read_log(log).frames  # raises on a truncated or corrupt log
    assert frames
    return list(frames)


BUSES = ("emb-mesh", "remote")


def _ecu_active_at_last_force(run_dir: Path) -> str:
    """Empty when the ECU was ACTIVE in the cycle of its last valid CORNER_ClampForce,
    i.e. when the plant died, and ACTIVE_BEFORE_KILL_CYCLES before; else which state it
    was in: an episode that began (or ended) while the plant still sent, and so no
    reaction to the kill."""
    ecu = json.loads((run_dir / "run.json").read_text())["nodes"]["ecu"]
    last_valid = ecu["last_valid_cycle"]["CORNER_ClampForce"]
    if last_valid is None:
        return "the ECU never had a valid force frame"
    state = [h for h in ecu["state_history"] if h["cycle"] <= last_valid][-1]
    if state["state"] == "ACTIVE" and last_valid - state["cycle"] >= ACTIVE_BEFORE_KILL_CYCLES:
        return ""
    return (f"the ECU was {state['state']} (since its cycle {state['cycle']}) in cycle {last_valid}, "
            f"its last valid force frame: an episode that began before the kill")


@pytest.mark.timeout(400)
@pytest.mark.parametrize("bus", BUSES)
def test_kill_plant_mid_brake_ecu_drives_zero_volt_within_sensor_timeout(tmp_path: Path, bus: str) -> None:
    result, run_dir, family = _run_and_kill(tmp_path, "plant", bus, usable=_ecu_active_at_last_force)
    log = run_dir / "run.asc"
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
    # CORNER_ClampForce is m, with a valid CORNER_MotorState m0 (<= m, every 10 cycles).
    # At m+3 the force times out: the ECU brakes on the estimate (DEGRADED) while the
    # MotorState is at most estimator_motor_state_max_age_cycles old, and is FAULT
    # (0 V) in the cycle it becomes older: m0 + max_age + 1.
    cfg = EcuConfig()
    ecu = json.loads((run_dir / "run.json").read_text())["nodes"]["ecu"]
    last_force = ecu["last_valid_cycle"]["CORNER_ClampForce"]
    last_motor = ecu["last_valid_cycle"]["CORNER_MotorState"]
    assert 0 <= last_force - last_motor < 10
    history = ecu["state_history"]
    fault_at = history[-1]
    assert fault_at["state"] == "FAULT", history[-5:]
    assert fault_at["cycle"] == max(last_force + cfg.force_timeout_cycles,
                                    last_motor + cfg.estimator_motor_state_max_age_cycles + 1)
    if fault_at["cycle"] > last_force + cfg.force_timeout_cycles:  # on the estimate in between
        assert history[-2] == {"cycle": last_force + cfg.force_timeout_cycles, "state": "DEGRADED"}
    # Seen on the bus: the recorder and the ECU get each frame from the relay one after
    # the other, so the last force frame can sit in the log up to one ECU cycle before
    # the ECU had it (seen on CI: after[4]); the ECU-side count above is the exact one.
    assert first_safe <= fault_at["cycle"] - last_force + 1
    print(f"\nplant killed: FAULT in ECU cycle {fault_at['cycle']} = last valid force frame "
          f"+{fault_at['cycle'] - last_force}; first 0 V frame on the bus = +{first_safe} frames "
          "after the last force frame")
    states = [status.unpack(f.data)["Status_EcuState"] for f in frames[last_force + 1 :] if f.arbitration_id == ID_STATUS]
    assert EcuState.FAULT in states


@pytest.mark.timeout(400)
@pytest.mark.parametrize("bus", BUSES)
def test_kill_ecu_mid_brake_corner_watchdog_cuts_the_motor(tmp_path: Path, bus: str) -> None:
    result, run_dir, family = _run_and_kill(tmp_path, "ecu", bus)
    log = run_dir / "run.asc"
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


#: how a killed python-can-remote server shows at its clients: the websocket's close
#: (FIN) or, when the killed process still had unread data, the kernel's reset (RST)
SERVER_GONE = ("Socket closed", "Connection reset by peer")


def _says_server_gone(text: str) -> bool:
    return any(words in text for words in SERVER_GONE)


@pytest.mark.timeout(400)
def test_kill_bus_server_every_node_exits_and_the_run_reports_it(tmp_path: Path) -> None:
    # the mesh has none; what is checked here does not depend on the ECU's state
    result, run_dir, family = _run_and_kill(tmp_path, "server", "remote", need_driving=False)
    log = run_dir / "run.asc"
    assert result.returncode == 1, result.stderr
    # the run says what happened: its own recorder or a node (exit code 3 = bus lost)
    # notices first, whichever reads the closed socket first
    noticed = ("bus lost" in result.stderr) or ("exit code 3" in result.stderr)
    assert noticed and _says_server_gone(result.stderr), result.stderr
    _assert_nothing_left(family)
    assert len(_frames(log)) >= MID_BRAKE_FORCE_FRAMES  # log closed and readable
    summary = json.loads((run_dir / "run.json").read_text())
    assert _says_server_gone(summary["error"]), summary["error"]
    for role in ("plant", "ecu", "vcu"):  # each node ran its cleanup (stats written on exit)
        assert summary["nodes"][role]["sent"], role


class _LaggingBus:
    """A bus whose reader is ``lag_s`` behind: frames every 1 ms, stamped on the wall
    clock, read one per ``read_s`` of the fake clock (slower than they come)."""

    def __init__(self, wall_s: float, lag_s: float, read_s: float, stamp_offset_s: float = 0.0) -> None:
        self.clock = 0.0
        self.read_s = read_s
        self.next_stamp = wall_s - lag_s + stamp_offset_s

    def now(self) -> float:
        return self.clock

    def recv(self, timeout: float) -> can.Message:
        self.clock += self.read_s
        msg = can.Message(arbitration_id=ID_MOTOR, data=bytes(8), is_extended_id=False,
                          timestamp=self.next_stamp)
        self.next_stamp += 1e-3
        return msg


class _Recorded(list):
    write = list.append
    on_message = list.append  # the monitor: counted here once more


def test_a_recorder_that_lags_the_bus_still_records_the_reaction_to_a_death() -> None:
    """The run records the survivors after a death up to frames stamped AFTER_FAILURE_S
    after it noticed the death, not for AFTER_FAILURE_S of its own reading: a recorder
    0.5 s behind the bus (a loaded 2-CPU machine, python-can-remote) would otherwise
    stop before the reaction was read (seen: a log without the ECU's 0 V frames)."""
    wall = 1_000_000.0
    bus = _LaggingBus(wall, lag_s=0.5, read_s=0.5e-3)
    log = _Recorded()
    _record_reaction(bus, log, log, wall, wall=lambda: wall, now=bus.now)
    stamps = [m.timestamp for m in log[::2]]
    assert stamps[-1] >= wall + AFTER_FAILURE_S > stamps[-2]  # up to the first frame after
    assert bus.clock > 3 * AFTER_FAILURE_S  # it read on well past the wall-time window
    # stamps that are not on the wall clock: the wall-time window only
    bus = _LaggingBus(wall, lag_s=0.5, read_s=0.5e-3, stamp_offset_s=-wall)
    log = _Recorded()
    _record_reaction(bus, log, log, wall, wall=lambda: wall, now=bus.now)
    assert AFTER_FAILURE_S <= bus.clock < AFTER_FAILURE_S + 0.01
    # a reader that never catches up: at most AFTER_FAILURE_MAX_S
    bus = _LaggingBus(wall, lag_s=10.0, read_s=1e-3)
    _record_reaction(bus, _Recorded(), _Recorded(), wall, wall=lambda: wall, now=bus.now)
    assert AFTER_FAILURE_MAX_S <= bus.clock < AFTER_FAILURE_MAX_S + 0.01
