"""ECU_Status: what the ECU task tells the VCU every ``status_period_cycles`` (10 ms).

Two kinds of signal (raw values, the DBC's layout):

* *latched* flags (:data:`LATCHED_SIGNALS`): set by any cycle since the previous status
  frame in which the event happened (an E2E or range error, a rate error, a rejected
  or implausible force, a saturated voltage), cleared after each status frame;
* *state* signals: the ECU state, the timeouts and driver reports as they are in the
  cycle of the frame, whether the ECU brakes on the estimated force, the believed clamp force (the
  estimate then) and the request in use (1 N, saturated to the signal's 0..50 000).
"""

from __future__ import annotations

from typing import Any

from firmware_model.com_contract import CORNER_MOTOR_STATE, VCU_BRAKE_REQUEST, DriverStatus
from firmware_model.scaling import CLAMP_FORCE

#: the flags that hold an event until the next ECU_Status frame
LATCHED_SIGNALS = (
    "Status_FltForceE2E",
    "Status_FltForceRange",
    "Status_FltMotorStateInvalid",
    "Status_FltRequestInvalid",
    "Status_VoltageSaturated",
    "Status_FltForceRate",
    "Status_FltForcePlausibility",
)


def status_signals(task: Any, latched: dict[str, int]) -> dict[str, int]:
    """Raw signals of the ECU_Status frame ``task`` (a :class:`firmware_model.ecu.EcuTask`)
    would send this cycle."""
    rx = task.rx
    signals = dict(latched)
    signals.update(
        Status_EcuState=int(task.state),
        Status_FltForceTimeout=int(task.force_timed_out),
        Status_FltMotorStateTimeout=int(rx[CORNER_MOTOR_STATE].timed_out),
        Status_FltDriverFault=int(task.driver_status == DriverStatus.FAULT),
        Status_FltDriverWatchdog=int(task.driver_status == DriverStatus.WATCHDOG),
        Status_FltActuatorLost=int(task.actuator_lost() or task.fault_actuator_lost),
        Status_FltRequestTimeout=int(rx[VCU_BRAKE_REQUEST].timed_out),
        Status_ForceEstimated=int(task.force_estimated),
        Status_ClampForce=min(task.believed_force_raw, CLAMP_FORCE.valid_max),
        Status_ForceRequest=min(task.request_in_use_raw, CLAMP_FORCE.valid_max),
    )
    return signals
