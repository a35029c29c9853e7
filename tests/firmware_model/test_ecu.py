"""The ECU task: every state transition, the timeouts, the safe outputs, the status frame."""

from __future__ import annotations

from pathlib import Path

import cantools
import pytest

from firmware_model.com import Com
from firmware_model.com_contract import DEFAULT_DBC_PATH, DriverStatus, EcuState, load_contract
from firmware_model.ecu import EcuTask
from firmware_model.ecu_config import EcuConfig
from firmware_model.errors import InputError
from firmware_model.frames import CanFrame
from firmware_model.stiffness_table import default_table

DB = cantools.database.load_file(DEFAULT_DBC_PATH, strict=True)
CONTRACT = load_contract()
CFG = EcuConfig()
TABLE = default_table()


def spindle_raw_for(force_n: int) -> int:
    """A spindle position (0.1 um) consistent with force_n through the stiffness table."""
    target = min(force_n, TABLE.values[-1])
    return next(z for z in range(TABLE.origin_raw, TABLE.end_raw + 1) if TABLE.force_raw(z) >= target)


class PController:
    """A small real integer controller: voltage_raw = 3/8 * error_raw (floor)."""

    def __init__(self) -> None:
        self.inputs: list[int] = []
        self.resets = 0

    def step(self, force_error_raw: int) -> int:
        self.inputs.append(force_error_raw)
        return (3 * force_error_raw) // 8

    def reset(self) -> None:
        self.resets += 1


class Bench:
    """The ECU with a corner and a VCU made of the real COM layer; one call = one cycle."""

    def __init__(self, controller: PController | None = None, config: EcuConfig | None = None) -> None:
        self.ctrl = controller or PController()
        self.ecu = EcuTask(self.ctrl, config or CFG)
        self.senders = Com(CONTRACT, {}, ["CORNER_ClampForce", "CORNER_MotorState", "VCU_BrakeRequest"])
        self.force_n = 0
        self.request_n = 0
        self.driver = DriverStatus.ACTIVE
        self.status: dict[str, int] | None = None  # last ECU_Status, decoded by cantools
        self.voltage: dict[str, int] = {}

    def frames(self, k: int, force: bool = True, motor: bool = True, request: bool = True,
               corrupt: tuple[str, ...] = ()) -> list[CanFrame]:
        out = []
        if force:
            out.append(self.senders.transmit("CORNER_ClampForce", {"ClampForce_Measured": self.force_n}))
        if motor and k % 10 == 0:
            out.append(self.senders.transmit("CORNER_MotorState", {
                "MotorState_DriverStatus": int(self.driver), "MotorState_SpindlePos": spindle_raw_for(self.force_n)}))
        if request and k % 10 == 0:
            out.append(self.senders.transmit("VCU_BrakeRequest", {"BrakeRequest_ClampForce": self.request_n}))
        by_id = {"CORNER_ClampForce": 0xB0, "CORNER_MotorState": 0xC0, "VCU_BrakeRequest": 0x100}
        for name in corrupt:
            out = [CanFrame(f.arbitration_id, bytes([f.data[0] ^ 0x01]) + f.data[1:])
                   if f.arbitration_id == by_id[name] else f for f in out]
        return out

    def cycle(self, **kw: object) -> EcuState:
        k = self.ecu.cycle
        tx = self.ecu.step(self.frames(k, **kw))  # type: ignore[arg-type]
        assert tx[0].arbitration_id == 0xA0
        self.voltage = DB.decode_message(0xA0, tx[0].data, scaling=False, decode_choices=False)
        assert self.voltage["VoltageCmd_MotorVoltage"] == self.ecu.voltage_raw
        assert len(tx) == (2 if k % 10 == 0 else 1)
        if len(tx) == 2:
            assert tx[1].arbitration_id == 0x180
            self.status = DB.decode_message(0x180, tx[1].data, scaling=False, decode_choices=False)
        return self.ecu.state

    def run(self, n: int, **kw: object) -> list[EcuState]:
        return [self.cycle(**kw) for _ in range(n)]

    def to_active(self, request_n: int = 5000, force_n: int = 1000) -> None:
        self.request_n, self.force_n = request_n, force_n
        assert self.run(10)[-1] == EcuState.ACTIVE

    @property
    def volts_raw(self) -> int:
        return self.voltage["VoltageCmd_MotorVoltage"]


# ----------------------------------------------------------------------------- start-up
def test_starts_in_init_and_stays_there_without_sensors() -> None:
    b = Bench()
    assert b.run(25, force=False, motor=False) == [EcuState.INIT] * 25
    assert b.volts_raw == 0 and b.voltage["VoltageCmd_DriveEnable"] == 0
    assert b.status["Status_EcuState"] == EcuState.INIT and b.status["Status_FltForceTimeout"] == 1
    assert b.ctrl.inputs == []


def test_init_to_ready_without_request() -> None:
    b = Bench()
    assert b.run(30, request=False) == [EcuState.READY] * 30
    assert b.volts_raw == 0 and b.voltage["VoltageCmd_DriveEnable"] == 0
    assert b.status["Status_EcuState"] == EcuState.READY and b.status["Status_FltRequestTimeout"] == 1


def test_all_valid_from_cycle_0_is_active_in_cycle_0_with_0_volt() -> None:
    b = Bench()
    assert b.cycle() == EcuState.ACTIVE
    assert b.ctrl.inputs == [0] and b.volts_raw == 0 and b.voltage["VoltageCmd_DriveEnable"] == 1
    assert b.status["Status_EcuState"] == EcuState.ACTIVE


def test_ready_to_active_when_the_request_arrives() -> None:
    b = Bench()
    b.run(20, request=False)
    b.request_n, b.force_n = 4000, 800
    assert b.cycle() == EcuState.ACTIVE
    assert b.ctrl.inputs == [3200] and b.volts_raw == (3 * 3200) // 8
    assert b.ctrl.resets == 1


def test_output_saturated_to_24_volt() -> None:
    b = Bench(config=EcuConfig(force_gradient_max_n_per_cycle=50_000))  # 0 -> 40 kN in one step
    b.request_n = 40_000
    b.run(10)
    assert b.volts_raw == 2400 and b.ecu.saturation_count == 10
    assert b.status["Status_VoltageSaturated"] == 1
    b.request_n, b.force_n = 0, 40_000
    b.run(10)
    assert b.volts_raw == -2400


# ----------------------------------------------------------------------------- sensor faults
@pytest.mark.parametrize("how", ["missing", "crc", "range", "repeated"])
def test_active_to_fault_after_3_cycles_without_a_valid_force(how: str) -> None:
    b = Bench()
    b.to_active()
    held = b.ecu.force_raw
    for i in range(1, 4):
        if how == "missing":
            state = b.cycle(force=False)
        elif how == "crc":
            state = b.cycle(corrupt=("CORNER_ClampForce",))
        elif how == "range":
            b.force_n = 50_001
            state = b.cycle()
        else:  # the sender repeats the counter of the last valid frame
            b.senders.tx["CORNER_ClampForce"].protector.counter -= 1
            state = b.cycle()
            assert b.ecu.rx["CORNER_ClampForce"].status.name == "REPEATED"
        if i < 3:
            assert state == EcuState.ACTIVE
            assert b.ecu.force_raw == held  # last valid value held
            assert b.ctrl.inputs[-1] == 5000 - held
        else:
            assert state == EcuState.FAULT
            assert b.ecu.voltage_raw == 0 and b.ecu.drive_enable == 0


def test_fault_is_in_the_next_status_frame_with_the_reason() -> None:
    b = Bench()
    b.to_active()  # cycles 0..9
    b.run(3, force=False)  # cycles 10..12: FAULT in 12
    b.run(7, force=False)  # ..19
    assert b.status["Status_EcuState"] == EcuState.ACTIVE  # the frame of cycle 10
    b.cycle(force=False)  # cycle 20 sends the status
    assert b.status["Status_EcuState"] == EcuState.FAULT
    assert b.status["Status_FltForceTimeout"] == 1 and b.volts_raw == 0


def test_e2e_and_range_flags_are_reported() -> None:
    b = Bench()
    b.to_active()  # cycles 0..9
    b.cycle()  # 10: status frame sent, latched flags cleared
    b.cycle(corrupt=("CORNER_ClampForce",))
    b.force_n = 60_000
    b.cycle()
    b.force_n = 1000
    b.run(8)  # 13..20: status frame of cycle 20
    assert b.ecu.state == EcuState.ACTIVE
    assert b.status["Status_FltForceE2E"] == 1 and b.status["Status_FltForceRange"] == 1
    b.run(10)
    assert b.status["Status_FltForceE2E"] == 0 and b.status["Status_FltForceRange"] == 0


@pytest.mark.parametrize("spindle_raw", [-30_001, -32_768])
def test_spindle_position_below_its_dbc_range_is_a_range_error(spindle_raw: int) -> None:
    """MotorState_SpindlePos is [-3|3] mm (raw -30 000..30 000, 0.1 um): a frame below
    -3 mm is a COM range error, not used (driver status not taken from it, no stiffness
    check) and reported as Status_FltMotorStateInvalid; -3 mm itself is valid."""
    assert CONTRACT.frame("CORNER_MotorState").signal("MotorState_SpindlePos").valid_min == -30_000
    b = Bench()
    b.to_active()  # cycles 0..9
    b.cycle()  # 10: valid MotorState; status frame sent, latched flags cleared
    assert b.status["Status_FltMotorStateInvalid"] == 0
    b.run(9)  # 11..19
    checks_before = (b.ecu.stiffness_errors, b.ecu.model_force_raw)

    def motor_state(spindle: int, driver: DriverStatus) -> CanFrame:
        return b.senders.transmit("CORNER_MotorState", {
            "MotorState_DriverStatus": int(driver), "MotorState_SpindlePos": spindle})

    # cycle 20: the out-of-range frame (reporting FAULT: it must not be believed)
    frames = b.frames(20, motor=False) + [motor_state(spindle_raw, DriverStatus.FAULT)]
    out = b.ecu.step(frames)
    motor = b.ecu.rx["CORNER_MotorState"]
    assert motor.status.name == "OK" and motor.range_error and motor.values is None
    assert motor.invalid_frame and not motor.e2e_error
    assert b.ecu.driver_status == DriverStatus.ACTIVE and b.ecu.state == EcuState.ACTIVE
    assert (b.ecu.stiffness_errors, b.ecu.model_force_raw) == checks_before
    status = DB.decode_message(0x180, out[1].data, scaling=False, decode_choices=False)
    assert status["Status_FltMotorStateInvalid"] == 1  # in the status frame of this cycle
    assert status["Status_FltDriverFault"] == 0 and status["Status_EcuState"] == EcuState.ACTIVE
    b.run(10)  # 21..30: valid MotorState at 30
    assert b.status["Status_FltMotorStateInvalid"] == 0  # latched flag cleared after sending
    # the lower limit itself is in range
    b.run(9)
    b.ecu.step(b.frames(40, motor=False) + [motor_state(-30_000, DriverStatus.ACTIVE)])
    assert b.ecu.rx["CORNER_MotorState"].valid and not b.ecu.rx["CORNER_MotorState"].range_error


def test_active_to_fault_when_motor_state_is_missing_30_cycles() -> None:
    b = Bench()
    b.to_active()  # last MotorState in cycle 0
    states = b.run(30, motor=False)  # cycles 10..39
    assert states[:20] == [EcuState.ACTIVE] * 20  # ages 10..29
    assert states[20] == EcuState.FAULT  # cycle 30: 30 cycles since cycle 0
    b.run(10, motor=False)
    assert b.status["Status_FltMotorStateTimeout"] == 1


def test_active_to_fault_when_the_driver_reports_fault() -> None:
    b = Bench()
    b.to_active()
    b.driver = DriverStatus.FAULT
    assert b.cycle() == EcuState.FAULT
    assert b.status["Status_FltDriverFault"] == 1 and b.volts_raw == 0


def test_one_driver_watchdog_report_is_flagged_but_not_a_fault() -> None:
    """FAULT needs driver_watchdog_fault_frames (2) reports: test_ecu_safety.py."""
    b = Bench()
    b.to_active()
    b.driver = DriverStatus.WATCHDOG
    assert b.cycle() == EcuState.ACTIVE
    assert b.status["Status_FltDriverWatchdog"] == 1 and b.ecu.driver_watchdog_reports == 1


def test_ready_to_fault() -> None:
    b = Bench()
    b.run(10, request=False)
    assert b.run(3, force=False, request=False)[-1] == EcuState.FAULT


def test_degraded_to_fault() -> None:
    b = Bench()
    b.to_active()
    b.run(30, request=False)
    assert b.ecu.state == EcuState.DEGRADED
    assert b.run(3, force=False, request=False)[-1] == EcuState.FAULT


def test_fault_to_ready_to_active_after_20_valid_force_frames() -> None:
    """After the gap the E2E check reports SYNC for 2 frames; then 20 valid frames."""
    b = Bench()
    b.to_active()
    b.run(5, force=False)
    assert b.ecu.state == EcuState.FAULT
    states = b.run(21)
    assert states[:21] == [EcuState.FAULT] * 21
    assert b.ecu.rx["CORNER_ClampForce"].status.name == "OK"
    assert b.cycle() == EcuState.ACTIVE  # FAULT -> READY -> ACTIVE in this cycle
    assert b.ecu.force_valid_run == 20


def test_a_broken_run_restarts_the_fault_recovery() -> None:
    b = Bench()
    b.to_active()
    b.run(5, force=False)
    b.run(15)
    b.cycle(corrupt=("CORNER_ClampForce",))
    assert b.run(19)[-1] == EcuState.FAULT
    assert b.cycle() == EcuState.ACTIVE


def test_fault_to_ready_when_no_request_is_qualified() -> None:
    b = Bench()
    b.to_active()
    states = b.run(80, force=False, request=False)
    assert EcuState.FAULT in states
    assert b.run(40, request=False)[-1] == EcuState.READY
    assert b.volts_raw == 0


# ----------------------------------------------------------------------------- request faults
def test_active_to_degraded_after_30_cycles_without_a_valid_request() -> None:
    b = Bench()
    b.to_active(request_n=8000, force_n=1000)  # last request at cycle 0
    states = b.run(21, request=False)  # cycles 10..30
    assert states[:20] == [EcuState.ACTIVE] * 20
    assert states[20] == EcuState.DEGRADED  # cycle 30
    assert b.ecu.request_in_use_raw == 8000


def test_corrupted_requests_count_as_missing() -> None:
    b = Bench()
    b.to_active(request_n=8000)
    assert b.run(21, corrupt=("VCU_BrakeRequest",))[-1] == EcuState.DEGRADED
    b.run(9, corrupt=("VCU_BrakeRequest",))
    assert b.status["Status_FltRequestInvalid"] == 1 and b.status["Status_FltRequestTimeout"] == 1


def test_degraded_holds_200_cycles_then_releases_at_20_n_per_cycle() -> None:
    b = Bench()
    b.to_active(request_n=8000, force_n=1000)
    b.run(21, request=False)  # DEGRADED entered in this last cycle (degraded cycle 0)
    requests = []
    for _ in range(600):
        b.cycle(request=False)
        requests.append(b.ecu.request_in_use_raw)
        assert b.ctrl.inputs[-1] == b.ecu.request_in_use_raw - 1000
    assert requests[:199] == [8000] * 199
    assert requests[199:203] == [7980, 7960, 7940, 7920]
    assert requests[598] == 0 and b.ecu.state == EcuState.DEGRADED
    assert requests.index(0) == 199 + 8000 // 20 - 1
    assert b.status["Status_ForceRequest"] == 0 and b.status["Status_EcuState"] == EcuState.DEGRADED


def test_a_second_degraded_episode_holds_its_request_for_the_full_hold_time_again() -> None:
    """The hold counter restarts per episode: after a first DEGRADED episode that went
    past its hold into the release ramp, the request comes back (ACTIVE), is lost
    again, and the second episode holds the new last valid request for the full
    ``degraded_hold_cycles`` before it ramps down at ``degraded_release_n_per_cycle``."""
    hold, rate = CFG.degraded_hold_cycles, CFG.degraded_release_n_per_cycle
    b = Bench()
    b.to_active(request_n=8000, force_n=1000)
    assert b.run(21, request=False)[-1] == EcuState.DEGRADED  # episode 1 entered (cycle 30)
    b.run(hold + 50, request=False)
    assert b.ecu.state == EcuState.DEGRADED and b.ecu.request_in_use_raw < 8000  # ramping
    b.request_n = 6000
    states = b.run(60)  # SYNC, SYNC, then the recovery run
    assert states[-1] == EcuState.ACTIVE and b.ecu.request_in_use_raw == 6000
    b.run(5)
    episode: list[int] = []
    state = b.ecu.state
    while state != EcuState.DEGRADED:  # request frames lost from here on
        assert state == EcuState.ACTIVE and b.ecu.cycle < 1000
        state = b.cycle(request=False)
    episode.append(b.ecu.request_in_use_raw)  # the entry cycle is degraded cycle 0
    for _ in range(hold + 3):
        assert b.cycle(request=False) == EcuState.DEGRADED
        episode.append(b.ecu.request_in_use_raw)
        assert b.ctrl.inputs[-1] == b.ecu.request_in_use_raw - 1000
    assert episode[:hold] == [6000] * hold
    assert episode[hold:] == [6000 - rate, 6000 - 2 * rate, 6000 - 3 * rate, 6000 - 4 * rate]


def test_degraded_to_active_after_3_valid_request_frames() -> None:
    """After a 3-slot gap the E2E check reports SYNC twice, then 3 valid frames."""
    b = Bench()
    b.to_active(request_n=8000)
    b.run(30, request=False)
    assert b.ecu.state == EcuState.DEGRADED
    b.request_n = 3000
    states = b.run(50)  # request frames at 40, 50, 60, 70, 80
    assert states[:40] == [EcuState.DEGRADED] * 40
    assert states[40] == EcuState.ACTIVE
    assert b.ecu.request_in_use_raw == 3000


def test_degraded_recovery_run_is_broken_by_an_invalid_frame() -> None:
    b = Bench()
    b.to_active(request_n=8000)
    b.run(30, request=False)
    b.run(40)  # SYNC, SYNC, OK, OK  (frames at 40, 50, 60, 70)
    assert b.ecu.state == EcuState.DEGRADED and b.ecu.request_valid_run == 2
    b.run(10, corrupt=("VCU_BrakeRequest",))  # frame at 80 corrupted
    assert b.ecu.request_valid_run == 0
    states = b.run(30)  # 90, 100, 110
    assert states[19] == EcuState.DEGRADED and states[20] == EcuState.ACTIVE


# ----------------------------------------------------------------------------- determinism, config
def _trace() -> list[bytes]:
    """Every payload the ECU sends over 300 cycles of a fixed input sequence (start-up,
    a request step at 50, ramping force, a lost force frame every 97 cycles and a lost
    request frame every 130): ECU_VoltageCmd every cycle, ECU_Status every 10th."""
    b = Bench()
    out = []
    for k in range(300):
        b.request_n = 0 if k < 50 else 12_000
        b.force_n = min(k * 37, 50_000)
        frames = b.frames(k, force=k % 97 != 5, request=k % 130 != 0)
        out += [f.data for f in b.ecu.step(frames)]
    return out


_TRACE_IN_A_FRESH_PROCESS = """
import importlib.util, json, sys
import firmware_model
spec = importlib.util.spec_from_file_location("ecu_trace_under_test", sys.argv[1])
module = importlib.util.module_from_spec(spec)
spec.loader.exec_module(module)
print(json.dumps({"package": firmware_model.__file__, "trace": [d.hex() for d in module._trace()]}))
"""


def test_bit_identical_for_identical_inputs(tmp_path: Path) -> None:
    """The same inputs give the same frames byte for byte: in this process (after
    whatever ran before it: a global, a cache or a shared contract mutated by an earlier
    run would show) and in two fresh interpreters with different hash seeds (an
    iteration over a set or a hash-ordered structure in the task path would show)."""
    import json
    import os
    import subprocess
    import sys

    import firmware_model

    here = _trace()
    assert len(here) == 300 + 30
    voltages = {d for d in here if len(d) == 4}
    assert len(voltages) > 100  # a real run: commands change (not all-zero frames)
    package_root = str(Path(firmware_model.__file__).resolve().parent.parent)
    for seed in ("0", "4242"):
        env = dict(os.environ, PYTHONHASHSEED=seed)
        env["PYTHONPATH"] = os.pathsep.join(filter(None, [package_root, env.get("PYTHONPATH")]))
        proc = subprocess.run([sys.executable, "-c", _TRACE_IN_A_FRESH_PROCESS, __file__],
                              cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120,
                              check=False)
        assert proc.returncode == 0, proc.stderr
        fresh = json.loads(proc.stdout.splitlines()[-1])
        assert Path(fresh["package"]).resolve() == Path(firmware_model.__file__).resolve()
        assert [bytes.fromhex(d) for d in fresh["trace"]] == here, f"PYTHONHASHSEED={seed}"
    assert _trace() == here  # and again in this process, after the first run


def test_frames_of_unknown_ids_are_ignored() -> None:
    b = Bench()
    b.to_active()
    b.ecu.step([CanFrame(0x7FF, b"\x00" * 8)] + b.frames(b.ecu.cycle))
    assert b.ecu.state == EcuState.ACTIVE and b.ecu._com.ignored_frames == 1


def test_wrong_dlc_is_invalid() -> None:
    b = Bench()
    b.to_active()
    for _ in range(3):
        k = b.ecu.cycle
        frames = [CanFrame(f.arbitration_id, f.data + b"\x00") if f.arbitration_id == 0xB0 else f for f in b.frames(k)]
        b.ecu.step(frames)
    assert b.ecu.state == EcuState.FAULT


@pytest.mark.parametrize("field", ["force_timeout_cycles", "degraded_hold_cycles", "status_period_cycles",
                                   "rx_burst_frames", "driver_watchdog_fault_frames",
                                   "force_gradient_max_n_per_cycle"])
@pytest.mark.parametrize("value", [0, -1, 2.5, True])
def test_bad_config_is_input_error(field: str, value: object) -> None:
    with pytest.raises(InputError, match=field):
        EcuConfig(**{field: value})  # type: ignore[arg-type]


@pytest.mark.parametrize(("field", "limit"), [("status_period_cycles", 1000), ("rx_burst_frames", 8),
                                              ("driver_watchdog_fault_frames", 10),
                                              ("driver_watchdog_window_frames", 16),
                                              ("force_gradient_max_n_per_cycle", 50_000)])
def test_config_upper_bounds(field: str, limit: int) -> None:
    wide = {"driver_watchdog_window_frames": 16}  # room for the largest fault count
    assert getattr(EcuConfig(**{**wide, field: limit}), field) == limit
    with pytest.raises(InputError, match=f"{field}: at most {limit}"):
        EcuConfig(**{**wide, field: limit + 1})


def test_the_watchdog_window_holds_the_fault_count() -> None:
    with pytest.raises(InputError, match="driver_watchdog_window_frames: at least"):
        EcuConfig(driver_watchdog_fault_frames=3, driver_watchdog_window_frames=2)


def test_ecu_task_path_has_no_float() -> None:
    import ast
    import inspect

    import firmware_model.ecu as ecu_module

    tree = ast.parse(inspect.getsource(ecu_module))
    assert not [n for n in ast.walk(tree) if isinstance(n, ast.Constant) and isinstance(n.value, float)]
    assert not [n for n in ast.walk(tree) if isinstance(n, ast.BinOp) and isinstance(n.op, ast.Div)]
