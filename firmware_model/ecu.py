"""The ECU's 1 ms task: COM receive, state machine, controller, COM transmit.

``EcuTask(controller, config).step(rx_frames)`` is one task cycle; the caller decides
when a cycle happens (no clock inside). Integers only: the controller maps a raw
force error (1 N LSB) to a raw voltage (0.01 V LSB); the output is saturated to the
valid +-2400 raw (+-24 V) of :data:`firmware_model.scaling.VOLTAGE`.

State machine (docs/contract.md draws it). Transitions are evaluated once per cycle,
in this order, each on the state left by the previous one (so INIT -> READY -> ACTIVE
can happen in one cycle):

0. Estimated braking (:mod:`firmware_model.force_estimator`), checked first:

   * ACTIVE/DEGRADED -> DEGRADED on the estimate (``force_estimated``, Status_ForceEstimated):
     the clamp force is lost (transition 1's timeout: no valid and plausible sample, the
     gradient check's rejections included) while the request is qualified and non-zero
     and in use, the
     estimator has an anchor learned in this application (a healthy sample with at
     least ``estimator_contact_min_n``) and the actuator is trusted
     (:meth:`EcuTask.actuator_trusted`: a valid MotorState at most
     ``estimator_motor_state_max_age_cycles`` (12) old, no driver FAULT, no lost
     actuator, the spindle moved at most ``estimator_max_step_raw`` since the last
     frame). A corner that goes silent (killed) is FAULT when its MotorState is overdue. The controller then works on the VCU's request and the force the spindle
     position gives (updated with every MotorState, 10 ms); Status_ClampForce reports it.
   * DEGRADED on the estimate -> FAULT: the actuator no longer trusted, the estimate
     over the request by more than the stiffness tolerance
     (:meth:`EcuTask.estimate_over_request`), or the request withdrawn (0 N) or lost
     (timeout). Nothing else leaves it: a sensor that comes back is not trusted again
     within the application (a stuck one the gradient check let through later fails
     the stiffness check: it stays ignored).

   Without an anchor (a sensor lost in the air gap), or with a sensor failed by the
   stiffness check (force and spindle disagree: either may be wrong; a MotorState
   delayed on the bus fails the check against a healthy sensor), transition 1 applies
   as before: FAULT.
1. READY/ACTIVE/DEGRADED -> FAULT: sensors not healthy, i.e. no valid and plausible
   CORNER_ClampForce for ``force_timeout_cycles`` (3), or no valid CORNER_MotorState
   for ``motor_state_timeout_cycles`` (30), or the corner reports a driver FAULT; or
   the actuator is lost: ``driver_watchdog_fault_frames`` (2) of the last
   ``driver_watchdog_window_frames`` (4) valid MotorState frames report a driver that
   does not apply the drive the ECU commanded in the previous cycle (WATCHDOG, DISABLED
   or INIT; the corner reports every trip, so episodes of lost commands in every second
   period count too); or the
   force sensor has failed: ``stiffness_fault_checks`` (2) consecutive stiffness
   checks failed, *latched* until :meth:`EcuTask.reset` (power cycle): a sensor
   confirmed wrong is not trusted again because its value matches the model for a
   moment as the brake creeps open at 0 V (test_ecu_safety.py,
   ``test_stuck_force_against_a_moving_spindle_faults_at_the_nth_check_and_is_latched``).
   INIT -> FAULT as well when the failure is latched before READY.
2. FAULT -> READY: a complete *recovery run* (:mod:`firmware_model.fault_recovery`):
   ``fault_recovery_frames`` (20) healthy cycles since entering FAULT with
   ``fault_recovery_motor_frames`` (2) valid MotorState frames, no latched force-sensor
   failure, no lost actuator in the report window. Healthy: a force sample accepted,
   MotorState fresh and its frame, if any, valid, reporting the driver neither FAULT
   nor WATCHDOG and passing the stiffness check with that cycle's force. Evidence
   against any of these restarts the run; a cycle without a force frame inside the
   force timeout (jitter) neither counts nor restarts it. So a driver FAULT in every
   other MotorState keeps the ECU in FAULT, and a silent MotorState needs two good
   frames again. The ``fault_retry_limit``-th (3rd) entry into FAULT within
   ``fault_retry_window_cycles`` (1000) latches it until :meth:`EcuTask.reset`.
3. INIT -> READY: sensors healthy.
4. READY -> ACTIVE: brake request qualified.
5. ACTIVE -> DEGRADED: request not qualified (no valid VCU_BrakeRequest for
   ``request_timeout_cycles``, 30).
6. DEGRADED -> ACTIVE: request re-qualified (``request_recovery_frames``, 3,
   consecutive valid request frames).

Safety monitors on the inputs (calibration and reasons in ecu_config.py):

* receive rate (:mod:`firmware_model.com` step 0): an input ID ahead of its period by
  more than ``rx_burst_frames`` (3) frames -> no frame of that cycle used (latched as
  Status_FltForceRate for the force, the Invalid flags for MotorState and request);
* force gradient (:mod:`firmware_model.plausibility`): a valid sample more than
  ``force_gradient_max_n_per_cycle`` x cycles from the last accepted one is rejected
  (``gradient_errors``, Status_FltForcePlausibility), a missing sample for the timeout;
* actuator lost: transition 1 (Status_FltDriverWatchdog: the report,
  Status_FltActuatorLost: the confirmed loss);
* stiffness check, in every cycle with a valid MotorState and an accepted force: the
  force the spindle position implies through the stiffness curve
  (:mod:`firmware_model.stiffness_table`) within ``stiffness_tolerance_n`` + model >>
  ``stiffness_tolerance_rel_log2`` of the measured one; a failure is latched as
  Status_FltForcePlausibility and counted (``stiffness_errors``).

The request is qualified by its first valid frame, and again by the recovery run
after a timeout. INIT, READY and FAULT send 0 V, DriveEnable 0; ACTIVE runs the
controller on (request - force); DEGRADED on the held request
(``degraded_hold_cycles``), then on a request ramped down to 0 N; DEGRADED on the
estimate on (request - estimated force). The estimator learns from every MotorState
cycle with an accepted force that passed the stiffness check while a request is in
use, and starts afresh when the request leaves 0 N.

Start-up: with valid sensor and request frames from cycle 0 on, the ECU is ACTIVE in
cycle 0 and its cycle-0 ECU_VoltageCmd carries controller.step(request - force).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

from firmware_model.com import Com, RxResult
from firmware_model.com_contract import (
    CORNER_CLAMP_FORCE,
    CORNER_MOTOR_STATE,
    ECU_STATUS,
    ECU_VOLTAGE_CMD,
    VCU_BRAKE_REQUEST,
    Contract,
    DriverStatus,
    EcuState,
    load_contract,
)
from firmware_model.ecu_config import EcuConfig
from firmware_model.ecu_status import LATCHED_SIGNALS, status_signals
from firmware_model.fault_recovery import FaultRecovery
from firmware_model.force_estimator import ForceEstimator
from firmware_model.frames import CanFrame
from firmware_model.plausibility import force_gradient_plausible
from firmware_model.scaling import VOLTAGE
from firmware_model.stiffness_table import StiffnessTable, default_table

__all__ = ["EcuTask", "EcuState", "EcuConfig", "RawController", "controller_step", "ECU_INPUTS",
           "ECU_OUTPUTS"]

#: the frames the ECU task receives and sends (contract names, in this order)
ECU_INPUTS = (VCU_BRAKE_REQUEST, CORNER_CLAMP_FORCE, CORNER_MOTOR_STATE)
ECU_OUTPUTS = (ECU_VOLTAGE_CMD, ECU_STATUS)

_RUNNING = frozenset({EcuState.ACTIVE, EcuState.DEGRADED})
#: driver states that apply no commanded voltage (a FAULT report is a sensor fault)
_NOT_DRIVING = frozenset({DriverStatus.WATCHDOG, DriverStatus.DISABLED, DriverStatus.INIT})
_FRAME_CAP = 1_000_000


def _count_up(count: int) -> int:
    """``count + 1``, saturated at ``_FRAME_CAP``: the ECU's frame and cycle counters
    stop there, as a fixed-width counter of the shipped ECU saturates instead of wrapping."""
    return min(count + 1, _FRAME_CAP)


class RawController(Protocol):
    """Any controller with an integer step: raw force error (1 N) -> raw voltage (0.01 V).

    The protocol has one optional extension, for controllers that need the request
    itself (an integrator reset at a zero request, a feed-forward): a class attribute
    ``takes_request = True`` makes the task call ``step(force_error_raw, request_raw)``
    with the request it works on this cycle (uint16, 1 N). Without it the call is
    ``step(force_error_raw)``, exactly as before (:func:`controller_step`). An optional
    ``reset()`` is called on READY -> ACTIVE.
    """

    def step(self, force_error_raw: int) -> int: ...


def controller_step(controller: RawController, force_error_raw: int, request_raw: int) -> int:
    """One controller step through the raw protocol (with the request if it takes one)."""
    if getattr(controller, "takes_request", False):
        return controller.step(force_error_raw, request_raw)  # type: ignore[call-arg]
    return controller.step(force_error_raw)


class EcuTask:
    """The ECU task. Public attributes are read-only views for logging and tests."""

    def __init__(
        self,
        controller: RawController,
        config: EcuConfig | None = None,
        contract: Contract | None = None,
        stiffness: StiffnessTable | None = None,
    ) -> None:
        self.controller = controller
        self.config = config if config is not None else EcuConfig()
        self.stiffness = stiffness if stiffness is not None else default_table()
        self.contract = contract if contract is not None else load_contract()
        self.contract.require()
        self.reset()

    def reset(self) -> None:
        """Power-on state: INIT, cycle 0, nothing received, E2E state machines fresh."""
        cfg = self.config
        self._com = Com(
            self.contract,
            rx_timeouts={
                CORNER_CLAMP_FORCE: cfg.force_timeout_cycles,
                CORNER_MOTOR_STATE: cfg.motor_state_timeout_cycles,
                VCU_BRAKE_REQUEST: cfg.request_timeout_cycles,
            },
            tx=ECU_OUTPUTS,
            rx_burst_frames={name: cfg.rx_burst_frames for name in ECU_INPUTS},
        )
        self.cycle = 0
        self.state = EcuState.INIT
        self.force_raw = 0  # believed clamp force (last accepted measurement), 1 N
        self.force_valid_run = 0  # consecutive cycles with an accepted ClampForce sample
        # cycles since the last accepted force sample (0: this cycle); starts timed out
        self.force_age_cycles = cfg.force_timeout_cycles
        self._force_reference = False  # a sample was accepted since reset (gradient reference)
        self.gradient_errors = 0  # COM-valid force samples rejected by the gradient check
        self.driver_status = DriverStatus.INIT
        # the last driver_watchdog_window_frames valid MotorState reports, newest in bit 0:
        # 1 = WATCHDOG while the ECU commanded drive
        self._watchdog_window = 0
        self.fault_actuator_lost = False  # the present FAULT was entered for a lost actuator
        self.recovery = FaultRecovery(cfg)  # the run out of FAULT and its retry latch
        self._recovery_evidence = 0  # this cycle's inputs for the recovery run: +1, 0, -1
        self._motor_ok_frame = False  # this cycle brought a valid, healthy MotorState
        self.stiffness_fail_run = 0  # consecutive failed stiffness checks
        self.stiffness_errors = 0  # failed stiffness checks since reset
        self.force_sensor_failed = False  # latched: stiffness_fault_checks failed in a row
        self.model_force_raw = 0  # force implied by the last checked spindle position, 1 N
        # estimated braking: the estimator, learning while the force sensor is healthy
        self.estimator = ForceEstimator(self.stiffness, cfg)
        self.force_estimated = False  # DEGRADED on the estimated force (until FAULT)
        self.estimated_force_raw = 0  # the estimate at the last valid spindle position, 1 N
        self.spindle_raw = 0  # spindle position of the last valid MotorState, 0.1 um
        self._have_spindle = False
        self._spindle_jump = False  # this cycle's MotorState moved beyond estimator_max_step_raw
        self.request_last_valid_raw = 0  # last valid VCU request, 1 N
        self.request_in_use_raw = 0  # the request the controller works on, 1 N
        self.request_qualified = False
        self.request_valid_run = 0  # consecutive valid request frames
        self._request_needed_run = 1  # 1 at start-up, recovery run after a timeout
        self.degraded_cycles = 0
        self.voltage_raw = 0  # last commanded voltage, 0.01 V
        self.drive_enable = 0
        self.saturation_count = 0
        self.rx: dict[str, RxResult] = {}
        self._latched: dict[str, int] = {}
        self._clear_latched()

    # ------------------------------------------------------------------ task cycle
    def step(self, rx_frames: Sequence[CanFrame]) -> list[CanFrame]:
        """One 1 ms task cycle; returns the frames to send in this cycle, in order."""
        rx = self._com.receive(rx_frames)
        self.rx = rx
        self._update_inputs(rx)
        self._transition()
        self._control()
        out = [
            self._com.transmit(
                ECU_VOLTAGE_CMD,
                {"VoltageCmd_DriveEnable": self.drive_enable, "VoltageCmd_MotorVoltage": self.voltage_raw},
            )
        ]
        if self.cycle % self.config.status_period_cycles == 0:
            out.append(self._com.transmit(ECU_STATUS, self.status_signals()))
            self._clear_latched()
        self.cycle += 1
        return out

    # ------------------------------------------------------------------ inputs
    def _update_inputs(self, rx: dict[str, RxResult]) -> None:
        cfg = self.config
        force = rx[CORNER_CLAMP_FORCE]
        accepted = False
        if force.values is not None:
            sample_raw = force.values["ClampForce_Measured"]
            if not self._force_reference or force_gradient_plausible(
                self.force_raw, sample_raw, self.force_age_cycles + 1, cfg.force_gradient_max_n_per_cycle
            ):
                accepted = True
                self.force_raw = sample_raw
                self._force_reference = True
            else:
                self.gradient_errors = _count_up(self.gradient_errors)
                self._latched["Status_FltForcePlausibility"] = 1
        if accepted:
            self.force_age_cycles = 0
            self.force_valid_run = _count_up(self.force_valid_run)
        else:
            self.force_age_cycles = _count_up(self.force_age_cycles)
            self.force_valid_run = 0
        if force.e2e_error or force.length_errors:
            self._latched["Status_FltForceE2E"] = 1
        if force.rate_error:
            self._latched["Status_FltForceRate"] = 1
        if force.range_error:
            self._latched["Status_FltForceRange"] = 1

        motor = rx[CORNER_MOTOR_STATE]
        if motor.values is not None:
            self.driver_status = DriverStatus(motor.values["MotorState_DriverStatus"])
            # the report reflects the commands up to the previous cycle: count it only
            # when the ECU commanded drive then (self.drive_enable is still last cycle's)
            # drive was commanded last cycle but the driver does not apply it: WATCHDOG
            # (commands lost), DISABLED or INIT (it got no command to drive); a driver
            # FAULT makes the sensors unhealthy instead
            lost = int(self.drive_enable == 1 and self.driver_status in _NOT_DRIVING)
            mask = (1 << cfg.driver_watchdog_window_frames) - 1
            self._watchdog_window = ((self._watchdog_window << 1) | lost) & mask
        if motor.invalid_frame:
            self._latched["Status_FltMotorStateInvalid"] = 1
        stiffness_ok = True
        if motor.values is not None and accepted:
            stiffness_ok = self._check_stiffness(motor.values["MotorState_SpindlePos"])
        self._spindle_jump = False
        if motor.values is not None:
            spindle_raw = motor.values["MotorState_SpindlePos"]
            self._spindle_jump = self._have_spindle and abs(spindle_raw - self.spindle_raw) > cfg.estimator_max_step_raw
            self.spindle_raw, self._have_spindle = spindle_raw, True
            if self.force_estimated:
                self.estimated_force_raw = self.estimator.estimate_raw(spindle_raw)
            elif accepted and stiffness_ok and self.request_in_use_raw > 0 and not self.force_sensor_failed:
                self.estimator.learn(spindle_raw, self.force_raw)  # a healthy sample of the application
        self._motor_ok_frame = motor.values is not None and stiffness_ok and self.driver_status not in (
            DriverStatus.FAULT, DriverStatus.WATCHDOG)
        # this cycle's evidence for a recovery run: +1 counts, -1 restarts, 0 neither (a
        # cycle without a force frame inside the force timeout: bus jitter)
        rejected = force.invalid_frame or (force.values is not None and not accepted)
        if (self.force_timed_out or rejected or motor.timed_out or motor.invalid_frame
                or (motor.values is not None and not self._motor_ok_frame)):
            self._recovery_evidence = -1
        else:
            self._recovery_evidence = 1 if accepted else 0

        req = rx[VCU_BRAKE_REQUEST]
        if req.values is not None:
            self.request_last_valid_raw = req.values["BrakeRequest_ClampForce"]
            self.request_valid_run = _count_up(self.request_valid_run)
        elif req.invalid_frame:
            self.request_valid_run = 0
        if req.invalid_frame:
            self._latched["Status_FltRequestInvalid"] = 1
        if req.timed_out:
            self.request_valid_run = 0
            if self.request_qualified:  # lost after it was qualified: recovery run needed
                self.request_qualified = False
                self._request_needed_run = cfg.request_recovery_frames
        elif not self.request_qualified and self.request_valid_run >= self._request_needed_run:
            self.request_qualified = True

    def _check_stiffness(self, spindle_raw: int) -> bool:
        """Measured force (accepted this cycle) against the stiffness curve at the
        spindle position sampled with it (both frames of corner cycle k); True if it passed."""
        cfg = self.config
        model = self.stiffness.force_raw(spindle_raw)
        self.model_force_raw = model
        tolerance = cfg.stiffness_tolerance_n + (model >> cfg.stiffness_tolerance_rel_log2)
        if -tolerance <= self.force_raw - model <= tolerance:
            self.stiffness_fail_run = 0
            return True
        self.stiffness_fail_run = _count_up(self.stiffness_fail_run)
        self.stiffness_errors = _count_up(self.stiffness_errors)
        self._latched["Status_FltForcePlausibility"] = 1
        if self.stiffness_fail_run >= cfg.stiffness_fault_checks:
            self.force_sensor_failed = True  # latched until reset()
        return False

    @property
    def believed_force_raw(self) -> int:
        """The clamp force the controller works on, 1 N: the last accepted measurement,
        or the estimate while DEGRADED on it."""
        return self.estimated_force_raw if self.force_estimated else self.force_raw

    @property
    def force_timed_out(self) -> bool:
        """No accepted (valid and plausible) clamp force for ``force_timeout_cycles``."""
        return self.force_age_cycles >= self.config.force_timeout_cycles

    def sensors_healthy(self) -> bool:
        """Clamp force and motor state fresh, and the corner reports no driver fault."""
        return (
            not self.force_timed_out
            and not self.rx[CORNER_MOTOR_STATE].timed_out
            and self.driver_status != DriverStatus.FAULT
        )

    def actuator_lost(self) -> bool:
        """The corner's driver reported not driving (WATCHDOG, DISABLED, INIT) while
        the ECU commanded drive in ``driver_watchdog_fault_frames`` (2) of the last
        ``driver_watchdog_window_frames`` (4) valid MotorState frames."""
        return self.driver_watchdog_reports >= self.config.driver_watchdog_fault_frames

    @property
    def driver_watchdog_reports(self) -> int:
        """Reports of a driver not driving (WATCHDOG, DISABLED, INIT) while the ECU
        commanded drive, among the last ``driver_watchdog_window_frames`` valid
        MotorState frames."""
        return bin(self._watchdog_window).count("1")

    @property
    def rate_errors(self) -> dict[str, int]:
        """Per input frame: cycles whose frames were dropped by the receive-rate check."""
        return {name: ch.total_rate_errors for name, ch in self._com.rx.items()}

    # ------------------------------------------------------------------ state machine
    def actuator_trusted(self) -> bool:
        """What estimated braking needs besides the force: a valid MotorState at most
        ``estimator_motor_state_max_age_cycles`` old, no driver FAULT, no lost actuator,
        the spindle position plausible (this cycle's frame, if any, moved at most
        ``estimator_max_step_raw``)."""
        motor = self.rx[CORNER_MOTOR_STATE]
        return (motor.cycles_since_valid <= self.config.estimator_motor_state_max_age_cycles
                and self.driver_status != DriverStatus.FAULT
                and not self.actuator_lost() and not self._spindle_jump)

    def _can_estimate(self, state: EcuState) -> bool:
        """The force signal is lost (no valid and plausible sample for the timeout) while
        braking on a trusted actuator with an estimate learned in this application:
        DEGRADED on the estimate, not FAULT. A sensor failed by the stiffness check is
        not: force and spindle disagree, and either may be the wrong one (a delayed
        MotorState fails the check against a healthy sensor)."""
        return (state in (EcuState.ACTIVE, EcuState.DEGRADED) and self.request_qualified
                and self.request_in_use_raw > 0 and self.request_last_valid_raw > 0
                and bool(self.estimator.have_anchor) and self.actuator_trusted()
                and self.force_timed_out and not self.force_sensor_failed)

    def estimate_over_request(self) -> bool:
        """The estimated force exceeds the request by more than the stiffness check's
        tolerance at the request (``stiffness_tolerance_n`` + request >>
        ``stiffness_tolerance_rel_log2``): the estimate, or the brake, has run away."""
        cfg = self.config
        request = self.request_last_valid_raw
        return (self.estimated_force_raw - request
                > cfg.stiffness_tolerance_n + (request >> cfg.stiffness_tolerance_rel_log2))

    def _transition(self) -> None:
        healthy = self.sensors_healthy()
        state = self.state
        if self.force_estimated and not (self.actuator_trusted() and self.request_qualified
                                         and self.request_last_valid_raw > 0
                                         and not self.estimate_over_request()):
            # the estimate is no longer trusted or runs over the request, or the VCU
            # withdrew the request
            state = EcuState.FAULT
            self.force_estimated = False
            self.fault_actuator_lost = self.actuator_lost()
            self.recovery.enter(self.cycle)
        elif self.force_estimated:
            pass  # DEGRADED on the estimate until FAULT
        elif self._can_estimate(state):
            state = EcuState.DEGRADED
            self.force_estimated = True
            self.estimated_force_raw = self.estimator.estimate_raw(self.spindle_raw)
        elif state in (EcuState.READY, EcuState.ACTIVE, EcuState.DEGRADED) and (
            not healthy or self.actuator_lost() or self.force_sensor_failed
        ):
            state = EcuState.FAULT
            # the reason stays on the bus for this FAULT: in FAULT the ECU no longer
            # commands drive, so the WATCHDOG reports stop counting (actuator_lost())
            self.fault_actuator_lost = self.actuator_lost()
            self.recovery.enter(self.cycle)
        elif state == EcuState.FAULT and self._recovered():
            state = EcuState.READY
            self.fault_actuator_lost = False
        if state == EcuState.INIT and self.force_sensor_failed:
            state = EcuState.FAULT
            self.recovery.restart()
        elif state == EcuState.INIT and healthy:
            state = EcuState.READY
        if state == EcuState.READY and self.request_qualified:
            state = EcuState.ACTIVE
            reset = getattr(self.controller, "reset", None)
            if callable(reset):
                reset()
        if state == EcuState.ACTIVE and not self.request_qualified:
            state = EcuState.DEGRADED
            self.degraded_cycles = 0
            self.request_in_use_raw = self.request_last_valid_raw
        elif state == EcuState.DEGRADED and self.request_qualified and not self.force_estimated:
            state = EcuState.ACTIVE
        self.state = state

    def _recovered(self) -> bool:
        """In FAULT: count this cycle into the recovery run; True once it is complete
        and the inputs are healthy (transition 2 of the module docstring)."""
        self.recovery.update(self._recovery_evidence, self._motor_ok_frame)
        return (
            self.recovery.complete
            and not self.force_sensor_failed
            and not self.actuator_lost()
            and self.sensors_healthy()
        )

    @property
    def fault_latched(self) -> bool:
        """FAULT latched until :meth:`reset`: entered ``fault_retry_limit`` times within
        ``fault_retry_window_cycles`` (:mod:`firmware_model.fault_recovery`)."""
        return self.recovery.latched

    # ------------------------------------------------------------------ control
    def _control(self) -> None:
        cfg = self.config
        state = self.state
        if state == EcuState.ACTIVE or self.force_estimated:
            if self.request_in_use_raw == 0 and self.request_last_valid_raw > 0 and not self.force_estimated:
                self.estimator.start_application()  # the request leaves 0 N
            self.request_in_use_raw = self.request_last_valid_raw
        elif state == EcuState.DEGRADED:
            if self.degraded_cycles >= cfg.degraded_hold_cycles:
                self.request_in_use_raw = max(0, self.request_in_use_raw - cfg.degraded_release_n_per_cycle)
            self.degraded_cycles += 1
        if state not in _RUNNING:
            self.request_in_use_raw = 0
            self.voltage_raw = 0
            self.drive_enable = 0
            return
        voltage_raw = int(controller_step(self.controller, self.request_in_use_raw - self.believed_force_raw,
                                          self.request_in_use_raw))
        if voltage_raw > VOLTAGE.valid_max or voltage_raw < VOLTAGE.valid_min:
            voltage_raw = VOLTAGE.valid_max if voltage_raw > 0 else VOLTAGE.valid_min
            self.saturation_count += 1
            self._latched["Status_VoltageSaturated"] = 1
        self.voltage_raw = voltage_raw
        self.drive_enable = 1

    # ------------------------------------------------------------------ status
    def _clear_latched(self) -> None:
        self._latched = dict.fromkeys(LATCHED_SIGNALS, 0)

    def status_signals(self) -> dict[str, int]:
        """Raw signals of the ECU_Status frame this cycle would send."""
        return status_signals(self, self._latched)
