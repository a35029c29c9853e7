"""The corner's side of the contract: voltage frame checks, driver watchdog, sensor frames."""

from __future__ import annotations

from dataclasses import dataclass

import cantools
import pytest

from firmware_model.com import Com
from firmware_model.com_contract import DEFAULT_DBC_PATH, DriverStatus, EcuState, load_contract
from firmware_model.ecu import EcuTask
from firmware_model.errors import InputError
from firmware_model.frames import CanFrame
from firmware_model.corner_com import CornerCom, CornerComConfig

DB = cantools.database.load_file(DEFAULT_DBC_PATH, strict=True)
CONTRACT = load_contract()


@dataclass
class Readings:
    clamp_force_n: float = 0.0
    motor_speed_rad_s: float = 0.0
    motor_current_a: float = 0.0
    spindle_position_m: float = 0.0


class Ecu:
    """A sender of ECU_VoltageCmd made of the real COM layer."""

    def __init__(self) -> None:
        self.com = Com(CONTRACT, {}, ["ECU_VoltageCmd"])

    def cmd(self, voltage_raw: int, enable: int = 1, corrupt: bool = False) -> list[CanFrame]:
        f = self.com.transmit("ECU_VoltageCmd", {"VoltageCmd_MotorVoltage": voltage_raw, "VoltageCmd_DriveEnable": enable})
        if corrupt:
            f = CanFrame(f.arbitration_id, f.data[:3] + bytes([f.data[3] ^ 0x80]))
        return [f]


def test_init_is_0_volt_until_the_first_valid_command() -> None:
    cc, ecu = CornerCom(), Ecu()
    assert cc.receive([]) == 0 and cc.driver_status == DriverStatus.INIT
    assert cc.receive(ecu.cmd(1234, corrupt=True)) == 0 and cc.driver_status == DriverStatus.INIT
    assert cc.receive(ecu.cmd(1234)) == 1234 and cc.driver_status == DriverStatus.ACTIVE
    assert cc.voltage_v == pytest.approx(12.34)


def test_drive_enable_0_is_disabled_0_volt() -> None:
    cc, ecu = CornerCom(), Ecu()
    cc.receive(ecu.cmd(500))
    assert cc.receive(ecu.cmd(900, enable=0)) == 0 and cc.driver_status == DriverStatus.DISABLED
    assert cc.receive(ecu.cmd(900)) == 900 and cc.driver_status == DriverStatus.ACTIVE


@pytest.mark.parametrize("how", ["missing", "crc", "range"])
def test_watchdog_holds_2_cycles_then_0_volt(how: str) -> None:
    cc, ecu = CornerCom(), Ecu()
    cc.receive(ecu.cmd(-700))
    applied = []
    for _ in range(5):
        if how == "missing":
            frames: list[CanFrame] = []
        elif how == "crc":
            frames = ecu.cmd(-700, corrupt=True)
        else:
            frames = ecu.cmd(2401)
        applied.append((cc.receive(frames), cc.driver_status))
    assert applied[:2] == [(-700, DriverStatus.ACTIVE)] * 2
    assert applied[2:] == [(0, DriverStatus.WATCHDOG)] * 3
    assert cc.watchdog_trips == 1


@pytest.mark.parametrize("below", [-2401, -30_000])
def test_voltage_below_the_dbc_range_is_a_range_error_and_never_applied(below: int) -> None:
    """-24 V is VoltageCmd_MotorVoltage's DBC minimum (raw -2400): below it the frame is
    a range error, like above +24 V: the last valid command is held for the 2 cycles of
    the watchdog, then 0 V; at power-on nothing valid was received: 0 V."""
    cc, ecu = CornerCom(), Ecu()
    assert cc.receive(ecu.cmd(-2400)) == -2400  # the limit itself is valid
    assert cc.receive(ecu.cmd(-700)) == -700 and cc.driver_status == DriverStatus.ACTIVE
    applied = []
    for _ in range(5):
        applied.append((cc.receive(ecu.cmd(below)), cc.driver_status))
        assert cc.last_rx.range_error and cc.last_rx.values is None and cc.last_rx.invalid_frame
    assert applied[:2] == [(-700, DriverStatus.ACTIVE)] * 2
    assert applied[2:] == [(0, DriverStatus.WATCHDOG)] * 3
    # from power-on: never applied, nothing to hold
    cc, ecu = CornerCom(), Ecu()
    for _ in range(3):
        assert cc.receive(ecu.cmd(below)) == 0 and cc.last_rx.range_error
        assert cc.driver_status != DriverStatus.ACTIVE


def test_watchdog_recovery_needs_3_valid_frames_after_sync() -> None:
    cc, ecu = CornerCom(), Ecu()
    cc.receive(ecu.cmd(300))
    for _ in range(4):
        cc.receive([])
    assert cc.driver_status == DriverStatus.WATCHDOG
    got = [cc.receive(ecu.cmd(300)) for _ in range(5)]
    assert [s.name for s in [cc.last_rx.status]] == ["OK"]
    assert got == [0, 0, 0, 0, 300]  # SYNC, SYNC, OK, OK, OK(3rd valid) -> drives


def test_recovery_run_broken_by_an_invalid_frame() -> None:
    cc, ecu = CornerCom(), Ecu()
    cc.receive(ecu.cmd(300))
    for _ in range(3):
        cc.receive([])
    got = [cc.receive(f) for f in (ecu.cmd(1), ecu.cmd(1), ecu.cmd(1), ecu.cmd(1), ecu.cmd(1, corrupt=True),
                                   ecu.cmd(1), ecu.cmd(1), ecu.cmd(1))]
    assert got == [0, 0, 0, 0, 0, 0, 0, 1]


def test_driver_fault_is_0_volt_and_reported() -> None:
    cc, ecu = CornerCom(), Ecu()
    cc.receive(ecu.cmd(1000))
    cc.driver_fault = True
    assert cc.receive(ecu.cmd(1000)) == 0 and cc.driver_status == DriverStatus.FAULT
    frames = cc.transmit(Readings())
    ms = DB.decode_message(0xC0, frames[1].data, decode_choices=False)
    assert ms["MotorState_DriverStatus"] == DriverStatus.FAULT
    cc.driver_fault = False
    # valid commands during the FAULT do not count: a fresh recovery run after it
    n = CornerComConfig().recovery_frames
    assert [cc.receive(ecu.cmd(1000)) for _ in range(n)] == [0] * (n - 1) + [1000]


@pytest.mark.parametrize("during_fault", ["crc", "missing"])
def test_leaving_driver_fault_needs_the_recovery_run_before_it_drives(during_fault: str) -> None:
    """The commands during the driver FAULT are corrupted (or lost), so no run of valid
    commands survives it: once ``driver_fault`` is cleared the driver stays at 0 V until
    ``recovery_frames`` consecutive valid commands have arrived (after a lost period the
    E2E check first reports SYNC twice: those frames are not valid commands)."""
    n = CornerComConfig().recovery_frames
    cc, ecu = CornerCom(), Ecu()
    assert cc.receive(ecu.cmd(800)) == 800 and cc.driver_status == DriverStatus.ACTIVE
    cc.driver_fault = True
    for _ in range(5):
        frames = ecu.cmd(800, corrupt=True) if during_fault == "crc" else []
        assert cc.receive(frames) == 0 and cc.driver_status == DriverStatus.FAULT
    cc.driver_fault = False
    sync_frames = 0 if during_fault == "crc" else 2
    applied = []
    for _ in range(sync_frames + n + 2):
        applied.append(cc.receive(ecu.cmd(800)))
        assert cc.driver_status != DriverStatus.FAULT
    assert applied == [0] * (sync_frames + n - 1) + [800] * 3
    assert cc.driver_status == DriverStatus.ACTIVE


def test_sensor_frames_every_cycle_and_motor_state_every_10th() -> None:
    cc = CornerCom()
    ids = [[f.arbitration_id for f in cc.transmit(Readings())] for _ in range(21)]
    assert ids[0] == [0xB0, 0xC0] and ids[10] == [0xB0, 0xC0] and ids[20] == [0xB0, 0xC0]
    assert all(i == [0xB0] for k, i in enumerate(ids) if k % 10)


def test_sensor_values_rounded_and_saturated() -> None:
    cc = CornerCom()
    frames = cc.transmit(Readings(12_345.5, -123.45, 7.005, 0.3e-3))
    cf = DB.decode_message(0xB0, frames[0].data, scaling=False)
    assert cf["ClampForce_Measured"] == 12_346  # half away from zero
    ms = DB.decode_message(0xC0, frames[1].data, decode_choices=False)
    assert ms["MotorState_Speed"] == pytest.approx(-123.5)
    assert ms["MotorState_Current"] == pytest.approx(7.01)
    assert ms["MotorState_SpindlePos"] == pytest.approx(0.3)  # mm
    sat = CornerCom().transmit(Readings(-50.0, 5000.0, -500.0, -1.0))
    assert DB.decode_message(0xB0, sat[0].data)["ClampForce_Measured"] == 0
    ms = DB.decode_message(0xC0, sat[1].data, decode_choices=False)
    assert (ms["MotorState_Speed"], ms["MotorState_Current"], ms["MotorState_SpindlePos"]) == (1000, -100, -3)
    big = CornerCom().transmit(Readings(70_000.0))
    assert DB.decode_message(0xB0, big[0].data)["ClampForce_Measured"] == 50_000


def test_non_finite_reading_is_refused() -> None:
    with pytest.raises(ValueError):
        CornerCom().transmit(Readings(float("nan")))


def test_bad_config() -> None:
    with pytest.raises(InputError, match="watchdog_cycles"):
        CornerComConfig(watchdog_cycles=0)


from plant.params import load_params  # noqa: E402

_PARAMS = load_params()


def _spindle_m(force_n: float) -> float:
    """Spindle position of the toy plant consistent with its force (the pad law, eq 13):
    the ECU's stiffness check compares the two."""
    return _PARAMS.pad_gap_m + force_n / _PARAMS.pad_n_per_m


class PController:
    def step(self, force_error_raw: int) -> int:
        return (3 * force_error_raw) // 8


def test_closed_loop_with_the_ecu_and_a_lost_ecu() -> None:
    """ECU and corner over the same contract; when the ECU stops, the corner cuts the
    motor within the watchdog time; when the corner reports a driver fault, the ECU faults."""
    ecu, cc, vcu = EcuTask(PController()), CornerCom(), Com(CONTRACT, {}, ["VCU_BrakeRequest"])
    force = 0.0
    for k in range(100):
        rx = cc.transmit(Readings(clamp_force_n=force, spindle_position_m=_spindle_m(force)))
        if k % 10 == 0:
            rx.append(vcu.transmit("VCU_BrakeRequest", {"BrakeRequest_ClampForce": 6000}))
        v = cc.receive(ecu.step(rx))
        force = max(0.0, force + 0.5 * v)
    assert ecu.state == EcuState.ACTIVE and cc.driver_status == DriverStatus.ACTIVE
    assert abs(force - 6000) < 10
    volts = [cc.receive([]) for _ in range(4)]  # the ECU is gone
    assert volts[2:] == [0, 0] and cc.driver_status == DriverStatus.WATCHDOG
    cc.driver_fault = True
    cc.receive([])
    states = []
    for k in range(100, 111):
        rx = cc.transmit(Readings(clamp_force_n=force, spindle_position_m=_spindle_m(force)))
        ecu.step(rx)
        states.append(ecu.state)
    assert states[0] == EcuState.FAULT  # MotorState of cycle 100 reports FAULT


def test_real_plant_and_fuzzy_ecu_brake_and_sensor_loss() -> None:
    """BrakeCorner + CornerCom + EcuTask(FixedFuzzyController) over the contract:
    a 10 kN application is reached and held; the clamp-force frames then stop: in the
    3rd cycle the ECU brakes on the force estimated from the spindle (DEGRADED) and
    keeps 10 kN; when the VCU withdraws the request it goes to FAULT and the corner
    applies 0 V from that cycle on."""
    from firmware_model.fuzzy_fixed import FixedFuzzyController
    from plant.corner import BrakeCorner

    corner, cc = BrakeCorner(), CornerCom()
    ecu, vcu = EcuTask(FixedFuzzyController.load()), Com(CONTRACT, {}, ["VCU_BrakeRequest"])
    forces, volts = [], []
    for k in range(500):
        rx = cc.transmit(corner.sensors())
        if k >= 250:
            rx = [f for f in rx if f.arbitration_id != 0xB0]  # clamp-force frames lost
        if k % 10 == 0:
            request = 10_000 if k < 400 else 0
            rx.append(vcu.transmit("VCU_BrakeRequest", {"BrakeRequest_ClampForce": request}))
        cc.receive(ecu.step(rx))
        volts.append(cc.voltage_raw)
        corner.advance(cc.voltage_v, 1e-3)
        forces.append(corner.sensors().clamp_force_n)
        if k == 249:
            assert ecu.state == EcuState.ACTIVE
            assert all(abs(f - 10_000) < 500 for f in forces[200:250])
        if k == 251:
            assert ecu.state == EcuState.ACTIVE and ecu.drive_enable == 1  # last force held
        if k == 252:
            assert ecu.state == EcuState.DEGRADED and ecu.force_estimated and ecu.drive_enable == 1
            assert ecu.status_signals()["Status_ForceEstimated"] == 1
        if k == 399:
            assert ecu.state == EcuState.DEGRADED
            # the paper's law leaves its own error (about 130 N): the estimate keeps it
            assert all(abs(f - forces[249]) < 100 for f in forces[252:400])
        if k == 400:
            assert ecu.state == EcuState.FAULT and not ecu.force_estimated  # request withdrawn
    assert volts[400:] == [0] * 100
    assert cc.driver_status == DriverStatus.DISABLED
