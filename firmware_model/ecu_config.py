"""Calibration of the ECU task: timeouts, recovery runs and the degraded policy.

Every time is counted in 1 ms task cycles (integers); no clock in the ECU.

=============================  =======  ==============================================
parameter                      default  meaning
=============================  =======  ==============================================
force_timeout_cycles             3      cycles without a valid CORNER_ClampForce (1 ms)
                                        before FAULT; 1..2 cycles: last valid value held
motor_state_timeout_cycles      30      cycles without a valid CORNER_MotorState
                                        (10 ms) before FAULT (2 frames lost tolerated)
request_timeout_cycles          30      cycles without a valid VCU_BrakeRequest (10 ms)
                                        before ACTIVE -> DEGRADED (2 frames lost tolerated)
fault_recovery_frames           20      consecutive valid CORNER_ClampForce frames
                                        (with MotorState healthy) to leave FAULT
request_recovery_frames          3      consecutive valid VCU_BrakeRequest frames to
                                        re-qualify the request after a request timeout
degraded_hold_cycles           200      DEGRADED: hold the last valid request this long
degraded_release_n_per_cycle    20      then ramp the request down to 0 N at this rate
                                        (20 N per cycle = 20 kN/s)
status_period_cycles            10      ECU_Status sent in cycles k with k % 10 == 0
=============================  =======  ==============================================
"""

from __future__ import annotations

from dataclasses import dataclass, fields

from firmware_model.errors import InputError


@dataclass(frozen=True)
class EcuConfig:
    """ECU calibration; all values are positive integers (cycles, frames, N/cycle)."""

    force_timeout_cycles: int = 3
    motor_state_timeout_cycles: int = 30
    request_timeout_cycles: int = 30
    fault_recovery_frames: int = 20
    request_recovery_frames: int = 3
    degraded_hold_cycles: int = 200
    degraded_release_n_per_cycle: int = 20
    status_period_cycles: int = 10

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise InputError(f"EcuConfig.{f.name}: positive integer expected, got {value!r}")
        if self.status_period_cycles > 1000:
            raise InputError("EcuConfig.status_period_cycles: at most 1000 cycles")
