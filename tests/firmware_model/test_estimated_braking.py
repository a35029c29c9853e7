"""Degraded braking on the estimated clamp force: every way in and out of it.

The ECU goes DEGRADED on the force estimated from the spindle (instead of FAULT) when
the force signal is lost or failed while it brakes on a trusted actuator with an
estimate learned in this application; it goes to FAULT with 0 V when the estimate is
no longer trusted (MotorState lost, driver FAULT, lost actuator, a spindle jump) or the
VCU withdraws (0 N) or loses the request. Each scenario runs through the Python model
and the C firmware on the same frames: both must send the same frames every cycle.
"""

from __future__ import annotations

from collections.abc import Callable

import pytest

from firmware_model.com import Com
from firmware_model.com_contract import DriverStatus, EcuState, load_contract
from firmware_model.ecu import EcuTask
from firmware_model.ecu_c import CEcuTask, c_ecu_unavailable
from firmware_model.ecu_c_check import state_differences
from firmware_model.ecu_config import EcuConfig
from firmware_model.frames import CanFrame
from firmware_model.stiffness_table import default_table

CONTRACT = load_contract()
CFG = EcuConfig()
TABLE = default_table()
HOLD_N = 8000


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


class Brake:
    """The ECU (Python, and C where built) fed by the corner's and the VCU's senders; a
    brake whose force follows the spindle: force = table(spindle). One step = one cycle."""

    def __init__(self) -> None:
        self.tasks = [EcuTask(PController(), CFG)]
        if c_ecu_unavailable() is None:
            from firmware_model.controllers import make_ecu_controller

            # the C task runs the table law; so does the Python twin of the comparison
            self.tasks = [EcuTask(make_ecu_controller("fuzzy"), CFG),
                          CEcuTask(make_ecu_controller("fuzzy"), CFG)]
        self.tx = Com(CONTRACT, {}, ["CORNER_ClampForce", "CORNER_MotorState", "VCU_BrakeRequest"])
        self.force_n = 0
        self.spindle_raw = spindle_raw_for(0)
        self.request_n = HOLD_N
        self.driver = DriverStatus.ACTIVE
        self.send_force: Callable[[int], bool] = lambda k: True
        self.send_motor: Callable[[int], bool] = lambda k: True
        self.send_request: Callable[[int], bool] = lambda k: True
        self.k = 0
        self.status: dict[str, int] = {}

    @property
    def ecu(self) -> EcuTask:
        return self.tasks[0]

    def move_to(self, force_n: int) -> None:
        self.force_n, self.spindle_raw = force_n, spindle_raw_for(force_n)

    def step(self) -> EcuState:
        frames: list[CanFrame] = []
        if self.send_force(self.k):
            frames.append(self.tx.transmit("CORNER_ClampForce", {"ClampForce_Measured": self.force_n}))
        if self.k % 10 == 0:
            if self.send_motor(self.k):
                frames.append(self.tx.transmit("CORNER_MotorState", {
                    "MotorState_DriverStatus": int(self.driver), "MotorState_SpindlePos": self.spindle_raw}))
            if self.send_request(self.k):
                frames.append(self.tx.transmit("VCU_BrakeRequest",
                                               {"BrakeRequest_ClampForce": self.request_n}))
        outs = [t.step(frames) for t in self.tasks]
        assert all(o == outs[0] for o in outs), f"cycle {self.k}: python and C differ: {outs}"
        if len(self.tasks) == 2:
            assert not state_differences(*self.tasks), state_differences(*self.tasks)
        if len(outs[0]) == 2:
            self.status = CONTRACT.frame("ECU_Status").unpack(outs[0][1].data)
        self.k += 1
        return self.ecu.state

    def run(self, n: int) -> list[EcuState]:
        return [self.step() for _ in range(n)]

    def apply_and_lose_the_sensor(self) -> None:
        """Brake to HOLD_N over 60 cycles (the estimator learns), then the force frames stop."""
        for k in range(60):
            self.move_to(HOLD_N * min(k, 40) // 40)
            self.step()
        assert self.ecu.state == EcuState.ACTIVE and self.ecu.estimator.slope_learned
        self.send_force = lambda k: False
        states = self.run(CFG.force_timeout_cycles + 1)
        assert EcuState.FAULT not in states
        assert self.ecu.state == EcuState.DEGRADED and self.ecu.force_estimated


def test_a_lost_sensor_while_braking_gives_degraded_on_the_estimate_reported_on_the_bus():
    brake = Brake()
    brake.apply_and_lose_the_sensor()
    assert brake.ecu.drive_enable == 1
    assert abs(brake.ecu.estimated_force_raw - HOLD_N) <= 20
    brake.run(10)
    assert brake.status["Status_EcuState"] == EcuState.DEGRADED
    assert brake.status["Status_ForceEstimated"] == 1 and brake.status["Status_FltForceTimeout"] == 1
    assert brake.status["Status_ClampForce"] == brake.ecu.estimated_force_raw


def test_the_estimate_follows_the_spindle_and_the_request():
    brake = Brake()
    brake.apply_and_lose_the_sensor()
    brake.request_n = 12_000
    brake.move_to(11_000)  # the spindle moved: the estimate with it, 10 ms later
    brake.run(20)
    assert abs(brake.ecu.estimated_force_raw - 11_000) <= 50
    assert brake.ecu.request_in_use_raw == 12_000  # the VCU's request, no degraded ramp
    assert brake.ecu.state == EcuState.DEGRADED and brake.ecu.voltage_raw > 0


def test_the_sensor_back_keeps_the_estimate_until_the_request_is_withdrawn():
    brake = Brake()
    brake.apply_and_lose_the_sensor()
    brake.send_force = lambda k: True
    assert set(brake.run(100)) == {EcuState.DEGRADED} and brake.ecu.force_estimated
    brake.request_n = 0
    states = brake.run(11)
    assert EcuState.FAULT in states and not brake.ecu.force_estimated
    assert brake.ecu.voltage_raw == 0 and brake.ecu.drive_enable == 0
    # a healthy sensor: the usual recovery run, then a new application learns afresh
    brake.move_to(0)
    brake.request_n = HOLD_N
    states = brake.run(60)
    assert states[-1] == EcuState.ACTIVE and not brake.ecu.estimator.have_anchor


@pytest.mark.parametrize("cut", ["motor_state_lost", "driver_fault", "spindle_jump",
                                 "request_lost", "request_withdrawn"])
def test_an_untrusted_estimate_or_no_request_ends_in_fault_and_zero_volt(cut):
    brake = Brake()
    brake.apply_and_lose_the_sensor()
    if cut == "motor_state_lost":
        brake.send_motor = lambda k: False  # one frame overdue is enough
        limit = CFG.estimator_motor_state_max_age_cycles + 10
    elif cut == "driver_fault":
        brake.driver = DriverStatus.FAULT
        limit = 11
    elif cut == "spindle_jump":
        brake.spindle_raw += CFG.estimator_max_step_raw + 1
        limit = 11
    elif cut == "request_lost":
        brake.send_request = lambda k: False
        limit = CFG.request_timeout_cycles + 10
    else:
        brake.request_n = 0
        limit = 11
    states = brake.run(limit)
    assert states[-1] == EcuState.FAULT and not brake.ecu.force_estimated
    assert brake.ecu.voltage_raw == 0 and brake.ecu.drive_enable == 0


def test_a_sensor_lost_before_any_contact_gives_fault():
    brake = Brake()
    brake.run(20)  # the request is qualified, the brake still in its gap: nothing learned
    assert brake.ecu.state == EcuState.ACTIVE and not brake.ecu.estimator.have_anchor
    brake.send_force = lambda k: False
    states = brake.run(CFG.force_timeout_cycles)
    assert states[-1] == EcuState.FAULT


def test_a_sensor_failed_by_the_stiffness_check_gives_fault_not_the_estimate():
    """Force and spindle disagree: either may be wrong (a MotorState delayed on the bus
    fails the check against a healthy sensor), so the ECU does not brake on the spindle."""
    brake = Brake()
    for k in range(60):
        brake.move_to(HOLD_N * min(k, 40) // 40)
        brake.step()
    stuck_n = brake.force_n
    states = []
    for k in range(60):  # the spindle goes on to 14 kN, the sensor says 8 kN
        brake.spindle_raw = spindle_raw_for(HOLD_N + 100 * k)
        brake.force_n = stuck_n
        states.append(brake.step())
    assert brake.ecu.force_sensor_failed and not brake.ecu.force_estimated
    assert EcuState.DEGRADED not in states and states[-1] == EcuState.FAULT
    assert brake.ecu.voltage_raw == 0 and brake.ecu.drive_enable == 0


def test_an_estimate_running_over_the_request_ends_in_fault():
    brake = Brake()
    brake.apply_and_lose_the_sensor()
    tolerance = CFG.stiffness_tolerance_n + (HOLD_N >> CFG.stiffness_tolerance_rel_log2)
    brake.move_to(HOLD_N + tolerance - 100)  # within the margin: still braking
    brake.run(11)
    assert brake.ecu.state == EcuState.DEGRADED and brake.ecu.force_estimated
    brake.move_to(HOLD_N + tolerance + 100)
    states = brake.run(11)
    assert states[-1] == EcuState.FAULT and brake.ecu.voltage_raw == 0
