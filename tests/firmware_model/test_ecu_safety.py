"""The ECU's safety monitors: lost actuator (driver watchdog), receive rate, force gradient."""

from __future__ import annotations

import random

import cantools
import pytest

from firmware_model.com import Com
from firmware_model.com_contract import DEFAULT_DBC_PATH, DriverStatus, EcuState, load_contract
from firmware_model.ecu import EcuTask
from firmware_model.ecu_config import EcuConfig
from firmware_model.frames import CanFrame
from firmware_model.stiffness_table import default_table
from firmware_model.corner_com import CornerCom

DB = cantools.database.load_file(DEFAULT_DBC_PATH, strict=True)
CONTRACT = load_contract()
CFG = EcuConfig()
N_WD = CFG.driver_watchdog_fault_frames
STEP = CFG.force_gradient_max_n_per_cycle
ID_FORCE = 0xB0
TABLE = default_table()


def spindle_raw_for(force_n: int) -> int:
    """The smallest spindle position (0.1 um) at which the stiffness table gives force_n."""
    lo, hi = -30_000, 30_000
    while lo < hi:
        mid = (lo + hi) // 2
        if TABLE.force_raw(mid) >= force_n:
            hi = mid
        else:
            lo = mid + 1
    return lo


class PController:
    def step(self, force_error_raw: int) -> int:
        return (3 * force_error_raw) // 8


class Rig:
    """The ECU fed by the real COM senders of corner and VCU; one call = one cycle."""

    def __init__(self, config: EcuConfig | None = None) -> None:
        self.ecu = EcuTask(PController(), config or CFG)
        self.senders = Com(CONTRACT, {}, ["CORNER_ClampForce", "CORNER_MotorState", "VCU_BrakeRequest"])
        self.force_n = 1000
        self.request_n = 5000
        self.driver = DriverStatus.ACTIVE
        self.spindle_raw: int | None = None  # None: consistent with force_n
        self.status: dict[str, int] = {}
        self.voltage: dict[str, int] = {}

    def force_frame(self, force_n: int | None = None) -> CanFrame:
        value = self.force_n if force_n is None else force_n
        return self.senders.transmit("CORNER_ClampForce", {"ClampForce_Measured": value})

    def slow_frames(self, k: int) -> list[CanFrame]:
        if k % 10:
            return []
        return [
            self.senders.transmit("CORNER_MotorState", {
                "MotorState_DriverStatus": int(self.driver),
                "MotorState_SpindlePos": spindle_raw_for(self.force_n) if self.spindle_raw is None
                else self.spindle_raw}),
            self.senders.transmit("VCU_BrakeRequest", {"BrakeRequest_ClampForce": self.request_n}),
        ]

    def step(self, force_frames: list[CanFrame] | None = None) -> EcuState:
        k = self.ecu.cycle
        fast = [self.force_frame()] if force_frames is None else force_frames
        tx = self.ecu.step(fast + self.slow_frames(k))
        self.voltage = DB.decode_message(0xA0, tx[0].data, scaling=False, decode_choices=False)
        if len(tx) == 2:
            self.status = DB.decode_message(0x180, tx[1].data, scaling=False, decode_choices=False)
        return self.ecu.state

    def run(self, n: int, **kw: object) -> list[EcuState]:
        return [self.step(**kw) for _ in range(n)]  # type: ignore[arg-type]

    def to_active(self) -> None:
        assert self.run(10)[-1] == EcuState.ACTIVE

    def to_next_report(self) -> list[EcuState]:
        """Cycles up to and including the next one with a MotorState frame."""
        states = [self.step()]
        while self.ecu.cycle % 10 != 1:
            states.append(self.step())
        return states


def safe_output(rig: Rig) -> bool:
    return rig.voltage["VoltageCmd_MotorVoltage"] == 0 and rig.voltage["VoltageCmd_DriveEnable"] == 0


# ----------------------------------------------------------------------------- lost actuator
def test_consecutive_watchdog_reports_while_driving_give_fault_and_zero_volt() -> None:
    rig = Rig()
    rig.to_active()
    rig.driver = DriverStatus.WATCHDOG
    for _ in range(N_WD - 1):
        assert rig.to_next_report()[-1] == EcuState.ACTIVE  # fewer reports: only flagged
        assert rig.status["Status_FltDriverWatchdog"] == 1 and rig.status["Status_EcuState"] == EcuState.ACTIVE
    states = rig.to_next_report()
    assert states[:-1] == [EcuState.ACTIVE] * (len(states) - 1)
    assert states[-1] == EcuState.FAULT and safe_output(rig)  # in the cycle of the N-th report
    assert rig.status["Status_EcuState"] == EcuState.FAULT and rig.status["Status_FltDriverWatchdog"] == 1
    assert rig.status["Status_FltActuatorLost"] == 1
    assert rig.ecu.sensors_healthy() and rig.ecu.actuator_lost()
    for _ in range(CFG.driver_watchdog_window_frames):
        rig.to_next_report()  # FAULT: no drive commanded, the reports stop counting ...
    assert rig.ecu.state == EcuState.FAULT and rig.ecu.driver_watchdog_reports == 0
    assert rig.status["Status_FltActuatorLost"] == 1  # ... but the reason stays on the bus


def test_watchdog_reports_count_over_a_window_of_reports() -> None:
    """A trip in every second report period is a lost actuator too; trips further
    apart than the window are single episodes the corner rode out."""
    window = CFG.driver_watchdog_window_frames
    rig = Rig()
    rig.to_active()
    rig.driver = DriverStatus.WATCHDOG
    assert rig.to_next_report()[-1] == EcuState.ACTIVE
    rig.driver = DriverStatus.ACTIVE
    for _ in range(window - 1):  # the trip leaves the window at its last report
        assert rig.to_next_report()[-1] == EcuState.ACTIVE
    assert rig.ecu.driver_watchdog_reports == 1
    rig.to_next_report()
    assert rig.ecu.driver_watchdog_reports == 0
    # alternating: WATCHDOG, ACTIVE, WATCHDOG -> FAULT at the second trip's report
    states = []
    for driver in (DriverStatus.WATCHDOG, DriverStatus.ACTIVE, DriverStatus.WATCHDOG):
        rig.driver = driver
        states.append(rig.to_next_report()[-1])
    assert states == [EcuState.ACTIVE, EcuState.ACTIVE, EcuState.FAULT]


def test_invalid_motor_state_frames_neither_count_nor_reset() -> None:
    rig = Rig()
    rig.to_active()
    rig.driver = DriverStatus.WATCHDOG
    rig.to_next_report()  # run 1
    k = rig.ecu.cycle
    while k % 10:
        rig.step()
        k = rig.ecu.cycle
    bad = [CanFrame(f.arbitration_id, bytes([f.data[0] ^ 1]) + f.data[1:]) if f.arbitration_id == 0xC0 else f
           for f in rig.slow_frames(k)]
    rig.ecu.step([rig.force_frame()] + bad)  # corrupted report: WRONGCRC
    assert rig.ecu.driver_watchdog_reports == 1 and rig.ecu.state == EcuState.ACTIVE
    states = rig.to_next_report()
    assert states[-1] == (EcuState.FAULT if N_WD == 2 else EcuState.ACTIVE)


def test_watchdog_reports_while_not_driving_do_not_count() -> None:
    """READY (no request) sends DriveEnable 0: a WATCHDOG report then is no lost actuator."""
    rig = Rig()
    rig.driver = DriverStatus.WATCHDOG
    frames_without_request = []
    for k in range(60):
        slow = [f for f in rig.slow_frames(k) if f.arbitration_id == 0xC0]
        rig.ecu.step([rig.force_frame()] + slow)
        frames_without_request.append(rig.ecu.state)
    assert frames_without_request == [EcuState.READY] * 60
    assert rig.ecu.driver_watchdog_reports == 0


def test_watchdog_report_in_the_first_cycle_does_not_count() -> None:
    """Cycle 0: nothing commanded before, whatever the corner reports."""
    rig = Rig()
    rig.driver = DriverStatus.WATCHDOG
    assert rig.step() == EcuState.ACTIVE and rig.ecu.driver_watchdog_reports == 0


def test_fault_is_left_only_when_the_driver_no_longer_reports_watchdog() -> None:
    rig = Rig()
    rig.to_active()
    rig.driver = DriverStatus.WATCHDOG
    for _ in range(N_WD):
        rig.to_next_report()
    assert rig.ecu.state == EcuState.FAULT
    # force frames stay valid all along: far more than the 20-frame recovery run
    states = rig.run(5 * CFG.fault_recovery_frames)
    assert states == [EcuState.FAULT] * len(states) and safe_output(rig)
    assert rig.ecu.force_valid_run >= CFG.fault_recovery_frames
    rig.driver = DriverStatus.DISABLED  # what the corner reports when it gets our 0 V frames
    # the healthy run starts after the last WATCHDOG report: 20 cycles later, at the
    # second good report, it is complete (FAULT -> READY -> ACTIVE in that cycle)
    states = rig.to_next_report() + rig.to_next_report()
    assert len(states) == CFG.fault_recovery_frames
    assert states[:-1] == [EcuState.FAULT] * (len(states) - 1)
    assert states[-1] == EcuState.ACTIVE
    assert rig.voltage["VoltageCmd_DriveEnable"] == 1


def _closed_loop(ecu: EcuTask, corner: CornerCom, cycles: int, lost: range = range(0)) -> tuple[list[EcuState], int]:
    """ECU and the real corner COM in the cycle order of docs/architecture.md (force
    constant: this is about the frames); the voltage frames of cycles ``lost`` are lost.
    Returns the ECU states and the longest run of WATCHDOG reports the ECU counted."""
    vcu = Com(CONTRACT, {}, ["VCU_BrakeRequest"])
    readings = type("R", (), {"clamp_force_n": 2000.0, "motor_speed_rad_s": 0.0, "motor_current_a": 0.0,
                              "spindle_position_m": spindle_raw_for(2000) * 1e-7})()
    states, longest = [], 0
    for k in range(cycles):
        rx = corner.transmit(readings)
        if k % 10 == 0:
            rx.append(vcu.transmit("VCU_BrakeRequest", {"BrakeRequest_ClampForce": 5000}))
        out = ecu.step(sorted(rx, key=lambda f: f.arbitration_id))
        states.append(ecu.state)
        longest = max(longest, ecu.driver_watchdog_reports)
        corner.receive([] if k in lost else out[:1])
    return states, longest


def test_with_the_real_corner_start_up_never_trips() -> None:
    corner, ecu = CornerCom(), EcuTask(PController())
    assert corner.driver_status == DriverStatus.INIT  # what MotorState 0 reports
    states, longest = _closed_loop(ecu, corner, 400)
    assert states == [EcuState.ACTIVE] * 400 and longest == 0


def test_with_the_real_corner_lost_commands_fault_at_the_nth_report() -> None:
    corner, ecu = CornerCom(), EcuTask(PController())
    states, _ = _closed_loop(ecu, corner, 300, lost=range(205, 300))
    # corner: WATCHDOG at 207 (3rd cycle without a command); the MotorState frames of
    # 210, 220, ... report it; FAULT in the cycle of the N-th report, not before
    first_fault = states.index(EcuState.FAULT)
    assert first_fault == 200 + 10 * N_WD
    assert states[first_fault:] == [EcuState.FAULT] * (300 - first_fault)


def test_with_the_real_corner_a_loss_it_rides_out_gives_one_report_and_no_fault() -> None:
    # WATCHDOG at +2, driving again on the 5th frame after the gap: one MotorState
    # sample (410 / 620) falls inside each episode
    for lost in (range(401, 406), range(611, 617)):
        corner, ecu = CornerCom(), EcuTask(PController())
        states, longest = _closed_loop(ecu, corner, 700, lost)
        assert corner.watchdog_trips == 1 and longest == 1
        assert states == [EcuState.ACTIVE] * 700


# ----------------------------------------------------------------------------- receive rate
def test_jitter_and_catch_up_bursts_on_the_nominal_rate_are_used() -> None:
    """Realtime: frames late by part of a cycle (1, 0, 2, ...) and the catch-up after a
    stall shorter than the timeout (0, 0, 3) keep a healthy run ACTIVE, every frame used."""
    rig = Rig()
    rig.to_active()
    pending: list[CanFrame] = []
    patterns = [1, 0, 2] * 100 + [0, 0, 3] * 50 + [1] * 10
    for deliver in patterns:
        pending.append(rig.force_frame())  # the corner sends one frame per cycle
        frames: list[CanFrame] = []
        if deliver:
            assert len(pending) == deliver  # the late frames arrive together
            frames, pending = pending, []
        assert rig.step(frames) == EcuState.ACTIVE
    assert rig.ecu.rate_errors["CORNER_ClampForce"] == 0
    assert rig.ecu.rx["CORNER_ClampForce"].status.name == "OK"


def test_a_sender_running_ahead_of_its_period_is_cut_off() -> None:
    rig = Rig()
    rig.to_active()
    rig.run(5)
    held = rig.ecu.force_raw
    states, reports = [], []
    for k in range(6):
        states.append(rig.step([rig.force_frame(held + 10 * k), rig.force_frame(held + 10 * k + 5)]))
        reports.append(dict(rig.status))
    # B = 3: the first 2 double cycles are on the allowance, then none is used
    assert rig.ecu.rx["CORNER_ClampForce"].rate_error
    assert rig.ecu.rate_errors["CORNER_ClampForce"] == 6 - (CFG.rx_burst_frames - 1)
    # none of its frames used: the force times out and the ECU brakes on the estimate
    # learned at the MotorState of cycle 10 (firmware_model.force_estimator)
    assert states[-1] == EcuState.DEGRADED and rig.ecu.force_estimated
    assert rig.ecu.believed_force_raw == rig.ecu.estimated_force_raw
    rig.to_next_report()
    reports.append(dict(rig.status))
    assert any(r["Status_FltForceRate"] for r in reports)  # its own flag on the bus
    assert reports[-1]["Status_ForceEstimated"] == 1


def test_strict_rule_with_one_frame_burst() -> None:
    rig = Rig(EcuConfig(rx_burst_frames=1))
    rig.to_active()
    rig.run(5)
    held = rig.ecu.force_raw
    assert rig.step([rig.force_frame(held + 100), rig.force_frame(held + 200)]) == EcuState.ACTIVE
    assert rig.ecu.force_raw == held and rig.ecu.rx["CORNER_ClampForce"].rate_error  # neither used
    assert rig.step() == EcuState.ACTIVE and rig.ecu.force_raw == rig.force_n  # next single one: used


def test_flood_on_the_force_id_faults_within_the_timeout_and_never_feeds_the_controller() -> None:
    rig = Rig()
    rig.to_active()
    gen = random.Random(5)
    states, forces = [], set()
    for _ in range(3000):
        garbage = [CanFrame(ID_FORCE, bytes(gen.randrange(256) for _ in range(4))) for _ in range(3)]
        states.append(rig.step([rig.force_frame()] + garbage))
        forces.add(rig.ecu.force_raw)
    first = states.index(EcuState.FAULT)
    assert first == CFG.force_timeout_cycles - 1
    assert states[first:] == [EcuState.FAULT] * (3000 - first)
    assert forces == {rig.force_n}  # no garbage value ever accepted
    assert rig.ecu.rate_errors["CORNER_ClampForce"] == 3000
    # flood over: SYNC twice after the long gap, then the 20-frame recovery run
    states = rig.run(2 + CFG.fault_recovery_frames)
    assert states[-2] == EcuState.FAULT and states[-1] == EcuState.ACTIVE


def test_a_request_flood_is_an_invalid_request() -> None:
    rig = Rig()
    rig.to_active()
    while rig.ecu.cycle % 10:
        rig.step()
    req = [rig.senders.transmit("VCU_BrakeRequest", {"BrakeRequest_ClampForce": 40_000})
           for _ in range(CFG.rx_burst_frames + 1)]
    rig.ecu.step([rig.force_frame()] + req)
    assert rig.ecu.rx["VCU_BrakeRequest"].rate_error and rig.ecu.request_last_valid_raw == rig.request_n


# ----------------------------------------------------------------------------- force gradient
def test_force_step_above_the_gradient_bound_is_rejected_at_the_bound_accepted() -> None:
    rig = Rig()
    rig.to_active()
    base = rig.ecu.force_raw
    rig.force_n = base + STEP
    rig.step()
    assert rig.ecu.force_raw == base + STEP and rig.ecu.gradient_errors == 0
    rig.force_n = base + 2 * STEP + 1
    rig.step()
    assert rig.ecu.force_raw == base + STEP and rig.ecu.gradient_errors == 1
    # one cycle later the reachable band is twice as wide: the same value now passes
    rig.step()
    assert rig.ecu.force_raw == base + 2 * STEP + 1 and rig.ecu.gradient_errors == 1
    rig.to_next_report()
    assert rig.status["Status_FltForcePlausibility"] == 1 and rig.ecu.state == EcuState.ACTIVE
    assert rig.status["Status_FltForceRange"] == 0  # the frame itself was in range


def test_downward_steps_are_bounded_too() -> None:
    rig = Rig()
    rig.force_n = 20_000
    rig.to_active()
    rig.force_n = 20_000 - STEP - 1
    rig.step()
    assert rig.ecu.force_raw == 20_000 and rig.ecu.gradient_errors == 1


def test_implausible_force_for_the_timeout_gives_fault() -> None:
    """A jump far beyond any reachable value (e.g. a sensor stuck elsewhere) is rejected
    until the timeout: FAULT and 0 V in the 3rd cycle, as for a missing frame."""
    rig = Rig()
    rig.force_n = 10_000
    rig.to_active()
    rig.force_n = 10_000 - 5 * STEP
    states = rig.run(CFG.force_timeout_cycles)
    assert states == [EcuState.ACTIVE] * (CFG.force_timeout_cycles - 1) + [EcuState.FAULT]
    assert safe_output(rig) and rig.ecu.force_timed_out


def test_gradient_window_grows_over_lost_frames() -> None:
    rig = Rig()
    rig.to_active()
    base = rig.ecu.force_raw
    rig.step([])  # one frame lost
    rig.force_n = base + 2 * STEP  # two cycles after the last accepted sample
    rig.step()
    assert rig.ecu.force_raw == base + 2 * STEP and rig.ecu.gradient_errors == 0


def test_first_sample_after_power_on_has_no_reference() -> None:
    rig = Rig()
    rig.force_n = 45_000
    assert rig.step() == EcuState.ACTIVE and rig.ecu.force_raw == 45_000


# ----------------------------------------------------------------------------- stiffness check
def ramp_to(rig: Rig, force_n: int) -> None:
    """Move the (consistent) force to force_n within the gradient bound, then 20 cycles."""
    while rig.force_n != force_n:
        rig.force_n += max(-STEP, min(STEP, force_n - rig.force_n))
        rig.step()
    rig.run(20)


def test_force_consistent_with_the_spindle_position_passes_every_check() -> None:
    rig = Rig()
    rig.to_active()
    for force in (0, 2000, 9000, 15_000, 30_000, 50_000, 45_000, 0):
        ramp_to(rig, force)
    assert rig.ecu.stiffness_errors == 0 and rig.ecu.state == EcuState.ACTIVE
    assert rig.ecu.cycle > 200  # checks ran all along (one per 10 cycles)


def test_stuck_force_against_a_moving_spindle_faults_at_the_nth_check_and_is_latched() -> None:
    rig = Rig()
    rig.force_n = 10_000
    rig.to_active()
    rig.spindle_raw = spindle_raw_for(10_000)
    # the spindle shows the force rising, the sensor still says 10 kN
    tol = CFG.stiffness_tolerance_n + (13_000 >> CFG.stiffness_tolerance_rel_log2)
    rig.spindle_raw = spindle_raw_for(10_000 + tol + 100)
    for _ in range(CFG.stiffness_fault_checks - 1):
        assert rig.to_next_report()[-1] == EcuState.ACTIVE
        assert rig.status["Status_FltForcePlausibility"] == 1
    assert rig.to_next_report()[-1] == EcuState.FAULT and safe_output(rig)
    assert rig.ecu.force_sensor_failed and rig.ecu.stiffness_errors == CFG.stiffness_fault_checks
    # consistent again (e.g. the stuck value matches as the brake creeps): stays FAULT
    rig.spindle_raw = None
    states = rig.run(10 * CFG.fault_recovery_frames)
    assert states == [EcuState.FAULT] * len(states) and rig.ecu.stiffness_fail_run == 0
    rig.ecu.reset()  # power cycle
    assert not rig.ecu.force_sensor_failed


def test_one_failed_check_then_a_good_one_does_not_fault() -> None:
    rig = Rig()
    rig.force_n = 10_000
    rig.to_active()
    for spindle in [spindle_raw_for(20_000), None] * 5:
        rig.spindle_raw = spindle
        assert rig.to_next_report()[-1] == EcuState.ACTIVE
    assert rig.ecu.stiffness_errors == 5 and not rig.ecu.force_sensor_failed


def test_tolerance_is_absolute_plus_relative() -> None:
    rig = Rig()
    rig.to_active()
    ramp_to(rig, 20_000)
    rig.spindle_raw = spindle_raw_for(20_000)
    model = TABLE.force_raw(rig.spindle_raw)
    tol = CFG.stiffness_tolerance_n + (model >> CFG.stiffness_tolerance_rel_log2)
    for delta, fails in ((tol, 0), (-tol, 0), (tol + 1, 1), (-tol - 1, 1)):
        before = rig.ecu.stiffness_errors
        rig.spindle_raw = None
        ramp_to(rig, model + delta)  # spindle consistent on the way: no failed check
        assert rig.ecu.stiffness_errors == before
        rig.spindle_raw = spindle_raw_for(20_000)  # now the model says `model`
        rig.to_next_report()
        assert rig.ecu.model_force_raw == model
        assert rig.ecu.stiffness_errors - before == fails, delta
        rig.spindle_raw = None
        rig.to_next_report()  # a passing check between: never 2 failures in a row
    assert not rig.ecu.force_sensor_failed


def test_check_is_skipped_without_a_force_sample_accepted_in_the_same_cycle() -> None:
    """Realtime: MotorState of corner cycle k may come one ECU cycle after its
    ClampForce; then there is no same-instant force to compare with."""
    rig = Rig()
    rig.force_n = 10_000
    rig.to_active()
    while rig.ecu.cycle % 10:
        rig.step()
    rig.spindle_raw = spindle_raw_for(40_000)
    rig.step([])  # MotorState (implausible position) without a force frame this cycle
    assert rig.ecu.stiffness_errors == 0 and rig.ecu.stiffness_fail_run == 0


def _latched_in_init(rig: Rig) -> tuple[list[EcuState], list[int]]:
    """Power-on with the corner's driver in FAULT (the ECU cannot leave INIT) and the
    force sensor contradicting the spindle: 10 kN measured, released brake. Runs until
    the cycle after the latch (the stiffness_fault_checks-th failed check, one check
    per MotorState frame); every output on the way must be the safe one. Returns the
    states and the Status_EcuState of the status frames sent on the way."""
    rig.driver = DriverStatus.FAULT
    rig.force_n = 10_000
    rig.spindle_raw = spindle_raw_for(0)
    states, reported = [], []
    for _ in range(10 * (CFG.stiffness_fault_checks - 1) + 2):
        states.append(rig.step())
        assert safe_output(rig), rig.ecu.cycle
        if rig.ecu.cycle % 10 == 1:  # the status frame of this cycle
            reported.append(rig.status["Status_EcuState"])
    return states, reported


def test_latched_sensor_failure_before_ready_goes_to_fault() -> None:
    """INIT -> FAULT directly: the ECU is in INIT (driver fault) while the failed
    stiffness checks accumulate, and the latch moves it to FAULT in the cycle of the
    last needed check, without passing through READY or ACTIVE."""
    rig = Rig()
    assert rig.ecu.state == EcuState.INIT
    states, reported = _latched_in_init(rig)
    n_init = 10 * (CFG.stiffness_fault_checks - 1)  # the last needed check is in cycle n_init
    assert states == [EcuState.INIT] * n_init + [EcuState.FAULT] * 2
    assert rig.ecu.force_sensor_failed and rig.ecu.stiffness_errors == CFG.stiffness_fault_checks
    # on the bus: INIT in every status frame before, FAULT in the one of cycle n_init
    assert reported == [EcuState.INIT] * (CFG.stiffness_fault_checks - 1) + [EcuState.FAULT]
    assert rig.status["Status_FltForcePlausibility"] == 1 and rig.status["Status_FltDriverFault"] == 1


@pytest.mark.parametrize("spindle_after", ["contradicting", "consistent"])
def test_stiffness_failure_latched_in_init_keeps_fault_after_the_driver_recovers(spindle_after: str) -> None:
    """INIT -> FAULT with a driver FAULT from power-on and the stiffness check failing;
    the driver then recovers (reports DISABLED, as it does on our 0 V frames) and every
    frame is valid for far longer than any recovery run: the ECU stays in FAULT with
    DriveEnable 0, whether the spindle still contradicts the force or now matches it."""
    rig = Rig()
    assert _latched_in_init(rig)[0][-1] == EcuState.FAULT
    rig.driver = DriverStatus.DISABLED
    if spindle_after == "consistent":
        rig.spindle_raw = None
    for _ in range(10 * CFG.fault_recovery_frames):
        assert rig.step() == EcuState.FAULT
        assert safe_output(rig), rig.ecu.cycle
    assert rig.ecu.sensors_healthy() and rig.ecu.force_valid_run >= CFG.fault_recovery_frames
    assert rig.ecu.driver_status == DriverStatus.DISABLED and rig.ecu.force_sensor_failed
    assert rig.status["Status_EcuState"] == EcuState.FAULT and rig.status["Status_FltDriverFault"] == 0
