"""Calibration of the ECU task: timeouts, recovery runs, safety monitors, degraded policy.

Every time is counted in 1 ms task cycles (integers); no clock in the ECU.

==============================  =======  ==============================================
parameter                       default  meaning (unit, allowed range)
==============================  =======  ==============================================
force_timeout_cycles              3      cycles without a valid *and plausible*
                                         CORNER_ClampForce (1 ms) before FAULT;
                                         1..2 cycles: last accepted value held
motor_state_timeout_cycles       30      cycles without a valid CORNER_MotorState
                                         (10 ms) before FAULT (2 frames lost tolerated)
request_timeout_cycles           30      cycles without a valid VCU_BrakeRequest (10 ms)
                                         before ACTIVE -> DEGRADED (2 frames lost tolerated)
fault_recovery_frames            20      consecutive healthy cycles since entering
                                         FAULT (force accepted, MotorState fresh, valid,
                                         driver neither FAULT nor WATCHDOG, stiffness
                                         check passed) to leave FAULT
fault_recovery_motor_frames       2      valid, healthy CORNER_MotorState frames in
                                         that run (frames, 1..10)
fault_retry_limit                 3      entries into FAULT within
fault_retry_window_cycles      1000      cycles that latch FAULT until reset
                                         (entries 2..10; cycles 1..60 000)
request_recovery_frames           3      consecutive valid VCU_BrakeRequest frames to
                                         re-qualify the request after a request timeout
degraded_hold_cycles            200      DEGRADED: hold the last valid request this long
degraded_release_n_per_cycle     20      then ramp the request down to 0 N at this rate
                                         (20 N per cycle = 20 kN/s)
status_period_cycles             10      ECU_Status sent in cycles k with k % 10 == 0
                                         (1..1000)
rx_burst_frames                   3      receive-rate check on every ECU input (frames,
                                         1..8): an input ID may run ahead of its
                                         nominal period by at most this many frames;
                                         a cycle beyond that -> none of its frames of
                                         that ID used (COM ``rate_error``, leaky bucket
                                         of firmware_model/com.py step 0); see below
driver_watchdog_fault_frames      2      valid CORNER_MotorState frames reporting
                                         DriverStatus WATCHDOG while the ECU commands
                                         drive, among the last
                                         driver_watchdog_window_frames -> FAULT (frames,
                                         1..10); see below
driver_watchdog_window_frames     4      the window of valid CORNER_MotorState frames
                                         over which those reports are counted (frames,
                                         driver_watchdog_fault_frames..16)
force_gradient_max_n_per_cycle  1500     largest plausible clamp-force change per task
                                         cycle (N/cycle = kN/s, 1..50 000); a step larger
                                         than this x cycles since the last accepted sample
                                         rejects the sample; see below
estimator_contact_min_n          500     estimated braking (firmware_model.force_estimator):
                                         a healthy sample anchors the estimate from this
                                         force on (N, 1..50 000; 50 000, the signal's
                                         top: practically never, no estimated braking)
estimator_learn_min_delta_n     1000     two healthy samples this far apart in force give
                                         the stiffness slope (N, 1..20 000)
estimator_slope_filter_log2        2     later slopes averaged in with weight 2^-this (1..8)
estimator_max_step_raw          2000     a spindle position moving more than this between
                                         two MotorState frames is implausible (0.1 um per
                                         10 ms, 1..60 000; 2000 = 20 mm/s, above the
                                         drive's top speed): estimated braking ends in FAULT
estimator_consistency_n          500     once a slope is learned, a healthy sample further
                                         than this from the estimate at its position is
                                         not learned (N, 1..50 000): a sensor stuck near
                                         the force does not become the anchor
estimator_resync_samples           4     ... unless that many in a row were refused: then
                                         it is learned (1..100)
estimator_motor_state_max_age_    12     estimated braking needs a valid MotorState at most
cycles                                   this many cycles old (one 10 ms period + 2 of
                                         jitter: a lost frame, or a silent corner, ends it
                                         in FAULT; 1..1000)
==============================  =======  ==============================================

Reasons for the safety-monitor values:

* ``rx_burst_frames = 3`` (= ``force_timeout_cycles``): every ECU input is cyclic at
  1 ms or 10 ms. In realtime mode release jitter puts two legitimate force frames
  into one cycle now and then, and a stall of the machine shorter than the force
  timeout is followed by a catch-up burst of up to 3 frames: both are on the nominal
  rate over the window and are used (newest wins, E2E checks every frame;
  tests/firmware_model/test_ecu_safety.py,
  ``test_jitter_and_catch_up_bursts_on_the_nominal_rate_are_used``). A B = 1 check
  flags those pairs and bursts as rate errors and drops them whole: the reference
  realtime log can/logs/step-realtime.asc, which replays identically into the ECU with
  B = 3 (tests/hil/replay/test_replay_ecu.py; ``emb-hil replay
  can/logs/step-realtime.asc --into ecu --cycle-rule aligned``), would no longer replay
  identically, and a 2-cycle bus stall followed by its catch-up burst would make 3
  cycles without a used force frame: FAULT, then the 20-frame recovery run. A babbling
  node on an input ID (random payloads pass CRC-8 and the counter window about 1 in
  2048 times; ``emb-hil faults e2e`` measures it) exceeds the rate for good: with 3
  extra frames per cycle (4 > 3) not one cycle is used; with 1 or 2 extra frames per
  cycle at most the first 2 cycles are used, then none: the channel times out
  (FAULT), the flood never feeds it. ``rx_burst_frames = 1`` gives the strict rule.
* ``driver_watchdog_fault_frames = 2`` of ``driver_watchdog_window_frames = 4``: one
  MotorState report (every 10 ms) can carry a short watchdog episode that the corner
  already ends itself (3 lost commands: WATCHDOG at +2, driving again on the 5th valid
  frame, ~9 cycles), so one report is only flagged (Status_FltDriverWatchdog). The
  corner reports every trip since its previous report (firmware_model/corner_com.py),
  so two reports with a trip within the last four (40 ms) mean the actuator keeps
  losing commands: lost actuator, FAULT, whether the episodes are back to back, in
  every period or in every second one. Worst-case latency from the first lost command
  to FAULT: the 3-cycle watchdog plus two report periods (3 + 10 + 10 cycles), FAULT
  on the bus with that cycle's ECU_Status. Only reports received while the ECU
  commanded drive in the previous cycle count (shift in a 0 otherwise): a corner that
  tripped before the ECU's first command (it runs its watchdog from power-on) reports
  that trip once, which counts for nothing.
* ``force_gradient_max_n_per_cycle = 1500``: the plant (plant/data/emb_default.toml)
  at the voltage limits changes the sampled clamp force by at most +367 N / -521 N
  per 1 ms (the cases that bound it: +-24 V bang-bang from the air gap up to 49 kN and
  back, the paper's Fig. 4 profile at 20 V (+293/-362) and 24 V (+367/-443), every
  closed-loop scenario (<= 323 N)); tests/firmware_model/test_plausibility.py
  re-derives this bound from the plant. Realtime jitter: two accepted samples ``n``
  cycles apart can be ``n + 1`` sample periods apart (a late sample, its successor
  lost, the next on time), so the bound must cover 521 (n + 1) / n, at most 1042 N
  for n = 1. 1500 N leaves 44 % on top of that (2.9x the plant's 521 N/ms) for
  parameter spread and sensor noise; a random value is still rejected with ~94 %
  probability (3000 N window of the 50 000 N range).
* stiffness check (``firmware_model/stiffness_table.py``, the plant's pad law from
  plant/data/emb_default.toml as an integer table): on the healthy plant the sampled
  force differs from the table at the sampled spindle position by at most 16 N
  (pad damping at full speed + quantisation; +-24 V bang-bang, Fig. 4 at 24 V,
  square wave at contact) plus the table's 40 N interpolation error. In realtime the
  MotorState and ClampForce frames of one corner cycle can be processed one cycle
  apart: up to 521 N more. 1000 N + 12.5 % covers that with margin and tolerates a
  12.5 % stiffness spread (pad wear or temperature changing the *gap* shifts the
  curve: a real ECU adapts the contact point; not modelled). A stuck sensor is seen
  once the real force moved ~1 kN + 12.5 % away from the stuck value; two failed
  checks in a row (20 ms) so that one transient sample cannot FAULT the brake.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

from firmware_model.errors import InputError

#: upper bounds of the parameters that have one (see the table above)
_MAX = {
    "status_period_cycles": 1000,
    "rx_burst_frames": 8,
    "driver_watchdog_fault_frames": 10,
    "driver_watchdog_window_frames": 16,
    "fault_recovery_motor_frames": 10,
    "fault_retry_limit": 10,
    "fault_retry_window_cycles": 60_000,
    "force_gradient_max_n_per_cycle": 50_000,
    "stiffness_tolerance_n": 50_000,
    "stiffness_tolerance_rel_log2": 16,
    "stiffness_fault_checks": 10,
    "estimator_contact_min_n": 50_000,
    "estimator_learn_min_delta_n": 20_000,
    "estimator_slope_filter_log2": 8,
    "estimator_max_step_raw": 60_000,
    "estimator_motor_state_max_age_cycles": 1000,
    "estimator_consistency_n": 50_000,
    "estimator_resync_samples": 100,
}


@dataclass(frozen=True)
class EcuConfig:
    """ECU calibration; all values are positive integers (cycles, frames, N/cycle)."""

    force_timeout_cycles: int = 3
    motor_state_timeout_cycles: int = 30
    request_timeout_cycles: int = 30
    fault_recovery_frames: int = 20
    fault_recovery_motor_frames: int = 2
    fault_retry_limit: int = 3
    fault_retry_window_cycles: int = 1000
    request_recovery_frames: int = 3
    degraded_hold_cycles: int = 200
    degraded_release_n_per_cycle: int = 20
    status_period_cycles: int = 10
    rx_burst_frames: int = 3
    driver_watchdog_fault_frames: int = 2
    driver_watchdog_window_frames: int = 4
    force_gradient_max_n_per_cycle: int = 1500
    stiffness_tolerance_n: int = 1000
    stiffness_tolerance_rel_log2: int = 3
    stiffness_fault_checks: int = 2
    estimator_contact_min_n: int = 500
    estimator_learn_min_delta_n: int = 1000
    estimator_slope_filter_log2: int = 2
    estimator_max_step_raw: int = 2000
    estimator_motor_state_max_age_cycles: int = 12
    estimator_consistency_n: int = 500
    estimator_resync_samples: int = 4

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise InputError(f"EcuConfig.{f.name}: positive integer expected, got {value!r}")
            if f.name in _MAX and value > _MAX[f.name]:
                raise InputError(f"EcuConfig.{f.name}: at most {_MAX[f.name]}, got {value!r}")
        if self.fault_retry_limit < 2:
            raise InputError(f"EcuConfig.fault_retry_limit: at least 2, got {self.fault_retry_limit}")
        if self.driver_watchdog_window_frames < self.driver_watchdog_fault_frames:
            raise InputError(
                f"EcuConfig.driver_watchdog_window_frames: at least driver_watchdog_fault_frames "
                f"({self.driver_watchdog_fault_frames}), got {self.driver_watchdog_window_frames}")
