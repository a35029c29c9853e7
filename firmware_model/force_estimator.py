"""The clamp force estimated from the spindle position, re-learned on every application.

When the force sensor is lost, the ECU still knows where the spindle is
(CORNER_MotorState, every 10 ms): the pad's stiffness turns that position into a
force. The stiffness calibration (:mod:`firmware_model.stiffness_table`) is the
nominal brake's; pad wear and heat move the contact point and change the slope, and
parts differ by +-30 % in stiffness. So the estimator learns both on the brake it
drives, from the healthy samples of the present application:

* **anchor**: the last healthy sample (spindle position, measured force) with at
  least ``estimator_contact_min_n`` of force (:class:`firmware_model.ecu_config.EcuConfig`
  holds the estimator's calibration): the estimate passes through it exactly;
* **slope** (N per position LSB): starts at the calibration table's slope at the
  anchor and is replaced by the measured one, (F_k - F_j) / (x_k - x_j), whenever two
  healthy samples of the application are at least ``estimator_learn_min_delta_n`` apart in
  force (the rise of an application gives it within its first samples);
* estimate at position x: ``anchor_force + slope * (x - anchor_pos)``, saturated to the
  force signal's 0..50 000 N; before the first anchor of an application, the
  calibration table's force at x (the nominal brake).

Once a slope is learned, a sample further than ``estimator_consistency_n`` from the
estimate at its position is not learned, up to ``estimator_resync_samples`` in a row
(then it is: a brake that really changed is followed): the force and the spindle must
agree. A sensor stuck near the true force passes the ECU's stiffness check (its
tolerance is 1 kN + 12.5 %) but not this one once the spindle moves or the stuck value
differs from the held force, so it does not become the anchor of the estimate the ECU
falls back on when the stiffness check confirms the failure.

The first learned slope is taken as measured, later ones are averaged in
(``slope += (measured - slope) / 2^estimator_slope_filter_log2``: noise on two samples
1 kN apart is a few per cent of one slope). :meth:`ForceEstimator.start_application`
forgets the anchor and the learned slope: the ECU calls it when the request leaves
0 N, so the learning of an application holds through its release. Apply/release hysteresis: the plant's pad force is
K (x - gap) + C x' (plant/model.py, eq 13); at the speeds of a brake application the
damping term is below 10 N (C = 3 kN s/m, spindle speeds below 3 mm/s), so the
estimator models none and its measured error says so (`python -m
hil.sim.estimator_check`: every scenario on every plant variant).

Accuracy (measured by that command; errors relative to the true force, samples >= 2 kN):
after the first slope of an application, the estimate 10 ms ahead is within 2.6 % on
every variant without sensor noise (3.7 % with 50 N rms); after a sensor loss the
spindle alone keeps it within 1.0 % (1.9 % with noise) for the rest of the run, on
every variant but one: a pad that keeps softening after the loss (hot-pad, -20 % over
1 s) is not seen by a position, and the error grows with it (up to 14 %). Before the
first slope the estimate is the calibration's, off by what the brake differs from the
nominal one (up to 74 % with half the pad gap).

Integer path (no float; rounding half away from zero; overflow saturates):

================  =========  =================  ====================  ==================
quantity          format     LSB                range                 note
================  =========  =================  ====================  ==================
spindle_raw       Q15.0      0.1 um             +-30 000 (signal)     MotorState_SpindlePos
force_raw         Q31.0      1 N                0..50 000             the force signal's
slope_q           Q15.16     1 N / LSB / 2^16   1 .. 2^26             > 0, saturated
product           Q47.16     (64-bit)           |slope * dx| < 2^43   exact in int64
estimate_raw      Q31.0      1 N                0..50 000             saturated
================  =========  =================  ====================  ==================
"""

from __future__ import annotations

from firmware_model.ecu_config import EcuConfig
from firmware_model.fixedpoint import round_div, round_shift, saturate
from firmware_model.stiffness_table import StiffnessTable

SLOPE_FRAC = 16  # slope_q fraction bits
SLOPE_Q_MAX = 1 << 26  # 1024 N per 0.1 um: far above any brake (nominal 12 N)
FORCE_MAX_RAW = 50_000  # the force signal's range, 1 N



def table_slope_q(table: StiffnessTable, spindle_raw: int) -> int:
    """The calibration table's slope at ``spindle_raw`` (the segment it lies in), Q16
    N per LSB, at least 1 (a flat segment: the last one at 50 kN)."""
    step = 1 << table.spacing_log2
    below = table.origin_raw + ((spindle_raw - table.origin_raw) >> table.spacing_log2) * step
    rise = table.force_raw(below + step) - table.force_raw(below)
    return saturate((rise << SLOPE_FRAC) >> table.spacing_log2, 1, SLOPE_Q_MAX)


class ForceEstimator:
    """Estimated clamp force from the spindle position (see the module docstring)."""

    def __init__(self, table: StiffnessTable, config: EcuConfig | None = None) -> None:
        self.table = table
        self.config = config if config is not None else EcuConfig()  # its estimator_* fields
        self.start_application()

    def start_application(self) -> None:
        """Forget the anchor and the learned slope (a new application starts)."""
        self.have_anchor = 0
        self.anchor_pos_raw = 0
        self.anchor_force_raw = 0
        self.slope_learned = 0  # 0: slope_q is the table's at the anchor
        self.slope_q = 0
        self.learn_pos_raw = 0  # the sample the next slope is measured from
        self.learn_force_raw = 0
        self.refused_run = 0  # samples in a row not learned for disagreeing with the estimate

    def learn(self, spindle_raw: int, force_raw: int) -> None:
        """A healthy sample: the force measured (accepted) with this spindle position."""
        cfg = self.config
        if force_raw < cfg.estimator_contact_min_n:
            return
        if self.slope_learned and self.refused_run < cfg.estimator_resync_samples and (
                abs(force_raw - self.estimate_raw(spindle_raw)) > cfg.estimator_consistency_n):
            self.refused_run += 1  # force and spindle disagree: not learned
            return
        self.refused_run = 0
        if not self.have_anchor:
            self.learn_pos_raw, self.learn_force_raw = spindle_raw, force_raw
        elif (abs(force_raw - self.learn_force_raw) >= cfg.estimator_learn_min_delta_n
              and spindle_raw != self.learn_pos_raw):
            slope = round_div((force_raw - self.learn_force_raw) << SLOPE_FRAC,
                               spindle_raw - self.learn_pos_raw)
            if slope > 0:  # a force that rose as the spindle went back: no slope
                slope = min(slope, SLOPE_Q_MAX)
                if self.slope_learned:
                    slope = self.slope_q + round_shift(slope - self.slope_q, cfg.estimator_slope_filter_log2)
                self.slope_q = saturate(slope, 1, SLOPE_Q_MAX)
                self.slope_learned = 1
            self.learn_pos_raw, self.learn_force_raw = spindle_raw, force_raw
        self.have_anchor = 1
        self.anchor_pos_raw, self.anchor_force_raw = spindle_raw, force_raw
        if not self.slope_learned:
            self.slope_q = table_slope_q(self.table, spindle_raw)

    def estimate_raw(self, spindle_raw: int) -> int:
        """The clamp force at ``spindle_raw``, 1 N (the table's before an anchor)."""
        if not self.have_anchor:
            return saturate(self.table.force_raw(spindle_raw), 0, FORCE_MAX_RAW)
        delta = round_shift(self.slope_q * (spindle_raw - self.anchor_pos_raw), SLOPE_FRAC)
        return saturate(self.anchor_force_raw + delta, 0, FORCE_MAX_RAW)
