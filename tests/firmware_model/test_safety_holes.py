"""The five holes an independent review found, each driven through the real EcuTask and
CornerCom with real protected frames (docs/reliability.md, "How the ECU and the corner
guard each other")."""

from __future__ import annotations

import numpy as np

from firmware_model.com import Com
from firmware_model.com_contract import DriverStatus, EcuState, load_contract
from firmware_model.corner_com import CornerCom
from firmware_model.ecu import EcuTask
from firmware_model.ecu_config import EcuConfig
from firmware_model.frames import CanFrame
from firmware_model.stiffness_table import SPINDLE_LSB_M, default_table

CONTRACT = load_contract()
CFG = EcuConfig()
#: the FAULT path's mechanics (recovery runs, latching) with estimated braking kept out:
#: this estimator anchors only at 50 kN, the force signal's top, above every force here
NO_ESTIMATE = EcuConfig(estimator_contact_min_n=50_000)
VOLTAGE_ID = CONTRACT.frame("ECU_VoltageCmd").frame_id
#: MotorState every 10th cycle: a watchdog episode is reported within 2 reports, and the
#: ECU confirms the lost actuator at the ``driver_watchdog_fault_frames``-th report
DETECTION_CYCLES = CornerCom().config.watchdog_cycles + 10 * (CFG.driver_watchdog_fault_frames + 1)


class PController:
    """A proportional law (raw N -> raw 0.01 V): drives whenever the force is short."""

    def step(self, force_error_raw: int) -> int:
        return (3 * force_error_raw) // 8


def spindle_raw_for(force_n: int) -> int:
    """A spindle position whose stiffness-curve force is ``force_n`` (within 1 raw)."""
    table = default_table()
    lo, hi = table.origin_raw, table.end_raw
    while lo < hi:
        mid = (lo + hi) // 2
        if table.force_raw(mid) < force_n:
            lo = mid + 1
        else:
            hi = mid
    return lo


class SensorReadings:
    """Constant corner readings (SI): the brake held at ``force_n``."""

    def __init__(self, force_n: float) -> None:
        self.clamp_force_n = force_n
        self.motor_speed_rad_s = 0.0
        self.motor_current_a = 0.0
        self.spindle_position_m = spindle_raw_for(int(force_n)) * SPINDLE_LSB_M


def closed_loop(cycles: int, lose_command=lambda k: False, request_n: int = 5000,
                force_n: float = 2000.0) -> dict[str, list[int]]:
    """ECU and corner COM in the cycle order of docs/architecture.md, the VCU's request
    every 10th cycle; ``lose_command(k)`` drops the ECU_VoltageCmd of cycle k."""
    ecu, corner = EcuTask(PController()), CornerCom()
    vcu = Com(CONTRACT, {}, ["VCU_BrakeRequest"])
    readings = SensorReadings(force_n)
    trace: dict[str, list[int]] = {"state": [], "drive": [], "applied": [], "driver": []}
    for k in range(cycles):
        rx = corner.transmit(readings)
        if k % 10 == 0:
            rx.append(vcu.transmit("VCU_BrakeRequest", {"BrakeRequest_ClampForce": request_n}))
        out = ecu.step(sorted(rx, key=lambda f: f.arbitration_id))
        applied = corner.receive([] if lose_command(k) else out[:1])
        trace["state"].append(int(ecu.state))
        trace["drive"].append(ecu.drive_enable and ecu.voltage_raw != 0)
        trace["applied"].append(applied)
        trace["driver"].append(int(corner.driver_status))
    return trace


def commanded_but_not_applied(trace: dict[str, list[int]]) -> list[int]:
    """Cycles in which the ECU is ACTIVE and commands drive while the corner applies 0 V."""
    return [k for k, (s, d, a) in enumerate(zip(trace["state"], trace["drive"], trace["applied"]))
            if s == EcuState.ACTIVE and d and a == 0]


# ------------------------------------------------------------------ hole 1
def test_commands_lost_from_power_on_trip_the_corner_and_fault_the_ecu():
    trace = closed_loop(300, lose_command=lambda k: True)
    # the corner's watchdog runs from power-on: WATCHDOG in its 3rd silent cycle
    assert trace["driver"][:3] == [DriverStatus.INIT] * 2 + [DriverStatus.WATCHDOG]
    assert set(trace["driver"][2:]) == {DriverStatus.WATCHDOG}
    assert set(trace["applied"]) == {0}
    missed = commanded_but_not_applied(trace)
    assert missed and max(missed) < DETECTION_CYCLES
    first_fault = trace["state"].index(EcuState.FAULT)
    assert set(trace["state"][first_fault:]) == {EcuState.FAULT}  # it stays safe
    assert not any(trace["drive"][first_fault:])


def test_commands_lost_from_cycle_50_behave_the_same():
    trace = closed_loop(300, lose_command=lambda k: k >= 50)
    missed = commanded_but_not_applied(trace)
    assert missed and max(missed) - 50 < DETECTION_CYCLES
    assert trace["state"][-1] == EcuState.FAULT


# ------------------------------------------------------------------ hole 2
def _babble(cycles: int, drive_enable: int, seed: int) -> tuple[np.ndarray, int]:
    """Genuine ECU_VoltageCmd frames (``drive_enable``, 5 V when enabled) plus three
    random frames per cycle on the same identifier; returns the applied raw voltages."""
    ecu_tx = Com(CONTRACT, {}, ["ECU_VoltageCmd"])
    corner = CornerCom()
    rng = np.random.default_rng(seed)
    noise = rng.integers(0, 256, size=(cycles, 3, 4), dtype=np.uint8)
    applied = np.zeros(cycles, np.int64)
    genuine_v = 500 if drive_enable else 0
    for k in range(cycles):
        frames = [ecu_tx.transmit("ECU_VoltageCmd", {"VoltageCmd_DriveEnable": drive_enable,
                                                     "VoltageCmd_MotorVoltage": genuine_v})]
        frames += [CanFrame(VOLTAGE_ID, bytes(noise[k, i])) for i in range(3)]
        applied[k] = corner.receive(frames)
    return applied, genuine_v


def test_a_babbler_on_the_command_id_never_drives_a_motor_the_ecu_holds_at_0v():
    applied, _ = _babble(200_000, drive_enable=0, seed=15)
    assert np.count_nonzero(applied) == 0


def test_a_babbler_on_the_command_id_only_ever_cuts_the_motor():
    applied, genuine_v = _babble(20_000, drive_enable=1, seed=16)
    assert set(np.unique(applied)) <= {0, genuine_v}
    assert np.count_nonzero(applied[10:]) == 0  # the flood ages the channel into the watchdog


# ------------------------------------------------------------------ hole 3
def test_intermittent_command_loss_between_two_reports_faults_the_ecu():
    # commands of cycles k % 10 in {1, 2, 3} lost from cycle 100: a trip in every period,
    # each over before the next MotorState
    trace = closed_loop(400, lose_command=lambda k: k >= 100 and k % 10 in (1, 2, 3))
    missed = commanded_but_not_applied(trace)
    assert missed and max(missed) - 100 < DETECTION_CYCLES
    first_fault = trace["state"].index(EcuState.FAULT)
    assert set(trace["state"][first_fault:]) == {EcuState.FAULT}


def test_one_loss_the_driver_rides_out_across_a_report_is_one_episode():
    # 6 commands lost just before a report: WATCHDOG in the MotorState of 620 only
    trace = closed_loop(700, lose_command=lambda k: 611 <= k <= 616)
    assert set(trace["state"]) == {EcuState.ACTIVE}


# ------------------------------------------------------------------ hole 4
class SensorSenders:
    """The corner's and the VCU's frames into the ECU, one cycle per :meth:`step`."""

    def __init__(self, config: EcuConfig | None = None) -> None:
        self.ecu = EcuTask(PController(), config)
        self.tx = Com(CONTRACT, {}, ["CORNER_ClampForce", "CORNER_MotorState", "VCU_BrakeRequest"])
        self.k = 0
        self.force_n = 2000

    def step(self, driver: DriverStatus | None = DriverStatus.ACTIVE) -> EcuState:
        """``driver`` None: the MotorState frame of this cycle (if any) is lost."""
        frames = [self.tx.transmit("CORNER_ClampForce", {"ClampForce_Measured": self.force_n})]
        if self.k % 10 == 0:
            if driver is not None:
                frames.append(self.tx.transmit("CORNER_MotorState", {
                    "MotorState_DriverStatus": int(driver),
                    "MotorState_SpindlePos": spindle_raw_for(self.force_n)}))
            frames.append(self.tx.transmit("VCU_BrakeRequest", {"BrakeRequest_ClampForce": 5000}))
        self.ecu.step(sorted(frames, key=lambda f: f.arbitration_id))
        self.k += 1
        return self.ecu.state


def test_one_driver_fault_report_holds_fault_for_the_whole_recovery_run():
    rig = SensorSenders()
    states = [rig.step() for _ in range(100)]
    assert states[-1] == EcuState.ACTIVE
    states = [rig.step(DriverStatus.FAULT)]  # cycle 100 reports FAULT
    states += [rig.step() for _ in range(99)]
    assert states[0] == EcuState.FAULT
    in_fault = states.index(EcuState.ACTIVE)
    assert in_fault >= CFG.fault_recovery_frames
    assert set(states[:in_fault]) == {EcuState.FAULT}


def test_a_driver_fault_in_every_other_report_keeps_the_ecu_in_fault():
    rig = SensorSenders()
    for _ in range(100):
        rig.step()
    states, enables = [], []
    for k in range(300):
        report = DriverStatus.FAULT if (k // 10) % 2 == 0 else DriverStatus.ACTIVE
        states.append(rig.step(report))
        enables.append(rig.ecu.drive_enable)
    assert set(states) == {EcuState.FAULT}
    assert set(enables) == {0}


def test_a_silent_motor_state_needs_two_good_reports_before_drive():
    rig = SensorSenders()
    for _ in range(100):
        rig.step()
    states = [rig.step(None) for _ in range(100)]  # MotorState lost for 100 cycles
    assert states[-1] == EcuState.FAULT
    states, valid_motor = [], []
    for _ in range(60):
        states.append(rig.step())
        valid_motor.append(rig.ecu.rx["CORNER_MotorState"].valid)
    first_valid = valid_motor.index(True)  # after the E2E check re-synchronised
    first_active = states.index(EcuState.ACTIVE)
    assert set(states[:first_active]) == {EcuState.FAULT}
    assert first_active >= first_valid + 10  # the second good report, not the first
    assert first_active >= first_valid + CFG.fault_recovery_frames - 1


# ------------------------------------------------------------------ hole 5
def test_a_stuck_sensor_failing_the_stiffness_check_restarts_the_recovery_run():
    """Force stuck at 5 kN while the spindle says 10 kN: every stiffness check fails,
    so no recovery run completes, whichever MotorState frames are lost."""
    for lost_report in (None, 2, 3):
        rig = SensorSenders(NO_ESTIMATE)
        rig.force_n = 10_000
        for _ in range(100):
            rig.step()
        assert rig.ecu.state == EcuState.ACTIVE
        rig.force_n = 5000  # stuck: the gradient check rejects, then accepts it (its bound grows)

        def spindle_says_10kn(driver: DriverStatus | None, k: int, rig: SensorSenders = rig) -> EcuState:
            frames = [rig.tx.transmit("CORNER_ClampForce", {"ClampForce_Measured": rig.force_n})]
            if rig.k % 10 == 0:
                if driver is not None:
                    frames.append(rig.tx.transmit("CORNER_MotorState", {
                        "MotorState_DriverStatus": int(driver),
                        "MotorState_SpindlePos": spindle_raw_for(10_000)}))
                frames.append(rig.tx.transmit("VCU_BrakeRequest", {"BrakeRequest_ClampForce": 10_000}))
            rig.ecu.step(sorted(frames, key=lambda f: f.arbitration_id))
            rig.k += 1
            return rig.ecu.state

        states = []
        for k in range(200):
            report_index = k // 10
            lost = lost_report is not None and k % 10 == 0 and report_index == lost_report
            states.append(spindle_says_10kn(None if lost else DriverStatus.ACTIVE, k))
        first_fault = states.index(EcuState.FAULT)
        assert set(states[first_fault:]) == {EcuState.FAULT}, lost_report


# ------------------------------------------------------------------ an ECU reset
def test_a_valid_stop_after_an_ecu_reset_cuts_the_motor_at_once():
    """The ECU's counter restarts after its reset: the corner's E2E check refuses the
    first frames for their counter (WRONGSEQUENCE, SYNC), but a DriveEnable 0 among
    them still stops the motor in its own cycle."""
    corner = CornerCom()
    before = Com(CONTRACT, {}, ["ECU_VoltageCmd"])
    for _ in range(20):
        applied = corner.receive([before.transmit("ECU_VoltageCmd", {
            "VoltageCmd_DriveEnable": 1, "VoltageCmd_MotorVoltage": 2000})])
    assert applied == 2000
    after = Com(CONTRACT, {}, ["ECU_VoltageCmd"])  # the reset ECU: counter from 0 again
    for _ in range(3):
        applied = corner.receive([after.transmit("ECU_VoltageCmd", {
            "VoltageCmd_DriveEnable": 0, "VoltageCmd_MotorVoltage": 0})])
        assert applied == 0
        assert corner.driver_status != DriverStatus.ACTIVE


def test_a_frame_refused_for_its_counter_never_makes_the_motor_drive():
    corner = CornerCom()
    before = Com(CONTRACT, {}, ["ECU_VoltageCmd"])
    for _ in range(20):
        corner.receive([before.transmit("ECU_VoltageCmd", {
            "VoltageCmd_DriveEnable": 0, "VoltageCmd_MotorVoltage": 0})])
    after = Com(CONTRACT, {}, ["ECU_VoltageCmd"])
    refused = [corner.receive([after.transmit("ECU_VoltageCmd", {
        "VoltageCmd_DriveEnable": 1, "VoltageCmd_MotorVoltage": 2000})]) for _ in range(2)]
    assert refused == [0, 0]  # WRONGSEQUENCE, SYNC: a drive command needs the counter


# ------------------------------------------------------------------ neighbours
def test_command_loss_in_every_second_report_period_faults_the_ecu():
    # trips at k % 20 == 3: the reports alternate WATCHDOG and ACTIVE
    trace = closed_loop(500, lose_command=lambda k: k >= 100 and k % 20 in (1, 2, 3))
    missed = commanded_but_not_applied(trace)
    assert missed and max(missed) - 100 < DETECTION_CYCLES + 10
    first_fault = trace["state"].index(EcuState.FAULT)
    assert set(trace["state"][first_fault:]) == {EcuState.FAULT}


def test_a_slow_babbler_never_drives_a_motor_the_ecu_holds_at_0v():
    """Random frames beside the ECU's genuine DriveEnable 0 command in short bursts
    (2, then 1, every 50 cycles) after which the receive-rate allowance refills, so the
    first frames of every burst are checked: a random frame that passes CRC, counter
    and range (about 1 in 2048) never outvotes the genuine stop."""
    ecu_tx = Com(CONTRACT, {}, ["ECU_VoltageCmd"])
    corner = CornerCom()
    rng = np.random.default_rng(17)
    driven = checked_random = passed_random = 0
    for k in range(400_000):
        frames = [ecu_tx.transmit("ECU_VoltageCmd", {"VoltageCmd_DriveEnable": 0,
                                                     "VoltageCmd_MotorVoltage": 0})]
        extra = {0: 2, 1: 1}.get(k % 50, 0)
        frames += [CanFrame(VOLTAGE_ID, bytes(rng.integers(0, 256, 4, dtype=np.uint8)))
                   for _ in range(extra)]
        driven += corner.receive(frames) != 0
        rx = corner.last_rx
        if extra and not rx.rate_error:
            checked_random += extra
            passed_random += len(rx.crc_valid_values) - 1  # beside the genuine frame
    assert checked_random > 10_000  # the random frames were really checked, not cut
    assert passed_random > 0  # some passed every check: the stop rule was needed
    assert driven == 0


def _force_drive_enable_0(frame: CanFrame) -> CanFrame:
    """The command as a sender-side fault would leave it: DriveEnable held at 0 before
    the E2E protection (CRC recomputed, counter live), so E2E cannot see it."""
    from firmware_model.e2e import p02_crc

    layout = CONTRACT.frame("ECU_VoltageCmd")
    raw = layout.unpack(frame.data)
    raw["VoltageCmd_DriveEnable"] = 0
    data = layout.pack(raw)
    data[0] = p02_crc(data, layout.data_id_list)
    return CanFrame(frame.arbitration_id, bytes(data))


def test_a_driver_that_reports_disabled_while_the_ecu_drives_is_a_lost_actuator():
    ecu, corner = EcuTask(PController()), CornerCom()
    vcu = Com(CONTRACT, {}, ["VCU_BrakeRequest"])
    readings = SensorReadings(2000.0)
    states, missed = [], []
    for k in range(300):
        rx = corner.transmit(readings)
        if k % 10 == 0:
            rx.append(vcu.transmit("VCU_BrakeRequest", {"BrakeRequest_ClampForce": 5000}))
        out = ecu.step(sorted(rx, key=lambda f: f.arbitration_id))
        cmd = out[:1] if k < 100 else [_force_drive_enable_0(out[0])]
        applied = corner.receive(cmd)
        states.append(ecu.state)
        if ecu.state == EcuState.ACTIVE and ecu.drive_enable and ecu.voltage_raw and applied == 0:
            missed.append(k)
    assert corner.driver_status == DriverStatus.DISABLED
    first_fault = states.index(EcuState.FAULT)
    assert missed and missed[0] >= 100 and first_fault - 100 < DETECTION_CYCLES
    # it retries (the window clears in FAULT) and latches at the fault_retry_limit-th entry
    entries = [k for k in range(1, 300) if states[k] == EcuState.FAULT != states[k - 1]]
    assert len(entries) == CFG.fault_retry_limit and ecu.fault_latched
    assert set(states[entries[-1]:]) == {EcuState.FAULT}
    assert len(missed) <= CFG.fault_retry_limit * DETECTION_CYCLES


def test_recovery_is_delayed_not_restarted_by_jitter_of_the_force_frames():
    """After a transient FAULT, force frames 1 cycle late now and then (0 frames, then
    2 in the next cycle): the recovery run waits in those cycles instead of restarting."""
    rng = np.random.default_rng(21)
    rig = SensorSenders(NO_ESTIMATE)
    for _ in range(100):
        rig.step()

    def cycle(deliver: int, pending: list[CanFrame]) -> EcuState:
        pending.append(rig.tx.transmit("CORNER_ClampForce", {"ClampForce_Measured": rig.force_n}))
        frames = []
        if deliver:
            frames, pending[:] = list(pending), []
        if rig.k % 10 == 0:
            frames.append(rig.tx.transmit("CORNER_MotorState", {
                "MotorState_DriverStatus": int(DriverStatus.ACTIVE),
                "MotorState_SpindlePos": spindle_raw_for(rig.force_n)}))
            frames.append(rig.tx.transmit("VCU_BrakeRequest", {"BrakeRequest_ClampForce": 5000}))
        rig.ecu.step(sorted(frames, key=lambda f: f.arbitration_id))
        rig.k += 1
        return rig.ecu.state

    pending: list[CanFrame] = []
    for _ in range(3):  # 3 force frames lost: FAULT
        rig.tx.transmit("CORNER_ClampForce", {"ClampForce_Measured": rig.force_n})
        cycle(0, [])
    assert rig.ecu.state == EcuState.FAULT
    states, late = [], False
    for _ in range(200):
        late = not late and rng.random() < 0.33  # never two late cycles in a row
        states.append(cycle(0 if late else 1, pending))
    assert EcuState.ACTIVE in states
    assert states.index(EcuState.ACTIVE) < 3 * CFG.fault_recovery_frames


def test_a_lost_actuator_is_not_recovered_while_its_reports_are_in_the_window():
    # two episodes, FAULT at the second report; with the reports still in the window the
    # ECU must not go back to ACTIVE (and so not FAULT again) in the next cycles
    trace = closed_loop(400, lose_command=lambda k: 95 <= k <= 97 or 105 <= k <= 107)
    states = trace["state"]
    first_fault = states.index(EcuState.FAULT)
    entries = sum(1 for a, b in zip(states, states[1:]) if a != EcuState.FAULT and b == EcuState.FAULT)
    assert entries == 1
    assert EcuState.ACTIVE in states[first_fault:]  # it does recover once the window is clean


def test_a_driver_fault_between_two_reports_is_reported():
    corner = CornerCom()
    ecu_tx = Com(CONTRACT, {}, ["ECU_VoltageCmd"])
    layout = CONTRACT.frame("CORNER_MotorState")
    readings = SensorReadings(2000.0)
    reports = []
    for k in range(60):
        frames = corner.transmit(readings)
        if k % 10 == 0:
            reports.append(layout.unpack(frames[1].data)["MotorState_DriverStatus"])
        corner.driver_fault = k % 10 == 1  # one cycle of driver FAULT after each report
        corner.receive([ecu_tx.transmit("ECU_VoltageCmd", {"VoltageCmd_DriveEnable": 1,
                                                           "VoltageCmd_MotorVoltage": 100})])
    assert reports[0] == DriverStatus.INIT
    assert set(reports[1:]) == {DriverStatus.FAULT}


def test_a_fault_that_keeps_coming_back_latches():
    """3 force frames lost in every 25: each burst is a FAULT the ECU recovers from;
    the 3rd entry within 1 s latches the FAULT (no ACTIVE/FAULT oscillation)."""
    rig = SensorSenders(NO_ESTIMATE)
    for _ in range(100):
        rig.step()
    states = []
    for k in range(1000):
        if k % 25 < 3:  # the corner's frame of this cycle is lost
            rig.tx.transmit("CORNER_ClampForce", {"ClampForce_Measured": rig.force_n})
            frames = []
            if rig.k % 10 == 0:
                frames = [rig.tx.transmit("CORNER_MotorState", {
                    "MotorState_DriverStatus": int(DriverStatus.ACTIVE),
                    "MotorState_SpindlePos": spindle_raw_for(rig.force_n)}),
                    rig.tx.transmit("VCU_BrakeRequest", {"BrakeRequest_ClampForce": 5000})]
            rig.ecu.step(sorted(frames, key=lambda f: f.arbitration_id))
            rig.k += 1
            states.append(rig.ecu.state)
        else:
            states.append(rig.step())
    entries = [k for k in range(1, len(states)) if states[k] == EcuState.FAULT != states[k - 1]]
    assert len(entries) == CFG.fault_retry_limit
    assert rig.ecu.fault_latched and set(states[entries[-1]:]) == {EcuState.FAULT}
