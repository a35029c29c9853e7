"""The paper's fuzzy map on a predicted error, plus a band-limited integral.

    e_p = e_k - tau / T (F_k - F_{k-1})      (tau = 2**rate_shift cycles: 2 ms;
                                              F_k = r_k - e_k, the measured force)
    V_k = fuzzy(e_p) + I_k
    I_{k+1} = I_k + Ki T sat(e_k, +-band_n)
                    only while |e_k| <= band_n or the force stalls (|F_k - F_{k-1}| <=
                    stall_n with a request), and not while the command is saturated
                    and e_k drives it further (clamping)
    I = 0 while the request is 0; V saturated to the supply, +-20 V.

Why each part (measured with ``emb-hil sim`` on the five scenarios, table in the
controller family's report):

* The paper's single-input map (:mod:`firmware_model.fuzzy_fixed`) is a proportional law:
  at zero error it gives 0 V while the back-drivable screw needs about 3 V (10 kN) to
  7 V (20 kN) to hold, so it settles 130-305 N short. The integral supplies that
  voltage; outside the band (the transient, where the map is at or near 20 V) it is
  frozen, so it cannot wind up during the force rise.
* A force that stalls outside the band still gets the integral: with twice the nominal
  friction the screw sticks about 660 N short of a 10 kN step, where the map's voltage
  no longer breaks it loose (`emb-hil compare --plants friction-x2`). Stalled means the
  force moved at most ``stall_n`` since the previous cycle (none after a reset), which no rise, release or sine does;
  the increment is then the error clamped to the band, the rate the integral has at the
  band's edge. The air gap stalls the force too, at 0 N: there the map gives 20 V, so
  the clamping keeps the integral out, except on slow requests (the ramp), which it
  then brings to the pads sooner.
* The map evaluated 2 ms ahead (the measured force's change over one cycle, doubled)
  brakes the motor before the force arrives: the rotor's kinetic energy at 20 V equals
  the spring energy of about 10 kN, so a law on the present error alone overshoots the
  10 kN step. The prediction differentiates the measurement, not the error: a new
  request (every 10 ms, up to 628 N apart on the 2 Hz sine) is no derivative kick, no
  one-cycle voltage spike. The force signal changes by at most a few hundred N per
  cycle; beyond the map's universe the prediction saturates with it.

Integer path (:mod:`firmware_model.fixedpoint` notation; rounding half away from zero,
overflow saturates). ``A`` = acc_frac (10), ``K`` = ki_shift (7), ``R`` = rate_shift (1):

=================  =========  ==============  ======================  ====================
quantity           format     LSB             range                   overflow / rounding
=================  =========  ==============  ======================  ====================
force_error_raw    Q31.0      1 N             saturated to +-65535    saturate
force_raw          Q31.0      1 N             request - error:        none needed
                                              -65535 .. 131070
prev_force_raw     Q31.0      1 N             as force_raw (state)    none needed
predicted_error    Q31.0      1 N             |e| + 2^R * 196605      none needed (< 2^23)
                                              then the map's universe saturate (table)
map_voltage_raw    Q15.0      0.01 V          +-2000 (table output)   table: 1 LSB of float
integ_acc          Q(31-A).A  0.01 V / 2^A    +-SUPPLY_LIMIT_RAW << A saturate; increment
                                              (+-2 048 000)           e * 2^K, exact
voltage_raw        Q15.0      0.01 V          +-SUPPLY_LIMIT_RAW      round acc >> A half
                                              (+-20 V)                away; sum saturated
=================  =========  ==============  ======================  ====================
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from firmware_model.fixedpoint import round_shift, saturate
from firmware_model.fuzzy_design import load_design
from firmware_model.fuzzy_fixed import FixedFuzzyController
from firmware_model.fuzzy_float import FloatFuzzyController
from firmware_model.scaling import SUPPLY_LIMIT_RAW, VOLTAGE

ERROR_LIMIT_RAW = 65_535  # |force error| the law uses, 1 N (the force signal's span)
CYCLE_S = 1e-3  # the ECU task period T


@dataclass(frozen=True)
class RateBandDesign:
    """Constants of the law (integer form; the float reference derives its gains)."""

    rate_shift: int = 1  # prediction horizon tau = 2**rate_shift cycles
    band_n: int = 512  # the integral acts only for |e| <= band_n
    ki_shift: int = 7  # integ_acc increment = e << ki_shift
    acc_frac: int = 10  # integ_acc LSB = 0.01 V / 2**acc_frac
    stall_n: int = 2  # and while a requested force moves <= stall_n (1 N) in a cycle

    def __post_init__(self) -> None:
        for name, hi in (("rate_shift", 4), ("band_n", 4096), ("ki_shift", 12), ("acc_frac", 16),
                         ("stall_n", 4096)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= hi:
                raise ValueError(f"RateBandDesign.{name} = {value!r}: an integer in 0..{hi}")
        if SUPPLY_LIMIT_RAW << self.acc_frac >= 1 << 31 or self.band_n << self.ki_shift >= 1 << 31:
            raise ValueError("RateBandDesign: integrator range overflows int32")

    @property
    def tau_s(self) -> float:
        return (1 << self.rate_shift) * CYCLE_S

    @property
    def ki_v_per_n_s(self) -> float:
        return (1 << self.ki_shift) / (1 << self.acc_frac) * VOLTAGE.lsb / CYCLE_S


def _round_half_away(value: float) -> int:
    magnitude = int(math.floor(abs(value) + 0.5))
    return magnitude if value >= 0 else -magnitude


class FloatFuzzyRateController:
    """The law in float with the float fuzzy reference (design-time oracle)."""

    takes_request = True

    def __init__(self, design: RateBandDesign | None = None,
                 fuzzy: FloatFuzzyController | None = None) -> None:
        self.design = design if design is not None else RateBandDesign()
        self.fuzzy = fuzzy if fuzzy is not None else FloatFuzzyController(load_design())
        self.reset()

    def reset(self) -> None:
        self.integral_v = 0.0
        self.prev_force_n: float | None = None

    def step(self, force_error_raw: int, request_raw: int) -> int:
        d = self.design
        e_n = float(saturate(force_error_raw, -ERROR_LIMIT_RAW, ERROR_LIMIT_RAW))
        force_n = request_raw - e_n
        have_prev = self.prev_force_n is not None
        prev = self.prev_force_n if self.prev_force_n is not None else force_n
        self.prev_force_n = force_n
        if request_raw == 0:
            self.integral_v = 0.0
        map_raw = _round_half_away(self.fuzzy.voltage_v(e_n - d.tau_s / CYCLE_S * (force_n - prev))
                                   / VOLTAGE.lsb)
        stalled = have_prev and request_raw != 0 and abs(force_n - prev) <= d.stall_n
        if abs(e_n) <= d.band_n or stalled:
            u_raw = map_raw + _round_half_away(self.integral_v / VOLTAGE.lsb)
            if abs(u_raw) < SUPPLY_LIMIT_RAW or u_raw * e_n < 0.0:  # clamping anti-windup
                limit_v = SUPPLY_LIMIT_RAW * VOLTAGE.lsb
                e_i_n = min(max(e_n, -d.band_n), d.band_n)
                self.integral_v = min(max(self.integral_v + d.ki_v_per_n_s * CYCLE_S * e_i_n,
                                          -limit_v), limit_v)
        raw = map_raw + _round_half_away(self.integral_v / VOLTAGE.lsb)
        return saturate(raw, -SUPPLY_LIMIT_RAW, SUPPLY_LIMIT_RAW)


class FixedFuzzyRateController:
    """The law on int32 words over the ECU's fuzzy table (the ECU implementation)."""

    takes_request = True

    def __init__(self, design: RateBandDesign | None = None,
                 table_controller: FixedFuzzyController | None = None) -> None:
        self.design = design if design is not None else RateBandDesign()
        self.map = table_controller if table_controller is not None else FixedFuzzyController.load()
        self._acc_max = SUPPLY_LIMIT_RAW << self.design.acc_frac
        self.reset()

    def reset(self) -> None:
        self.integ_acc = 0
        self.prev_force_raw = 0
        self.have_prev = 0  # 0 after reset: the first cycle has no change of force

    def step(self, force_error_raw: int, request_raw: int) -> int:
        d = self.design
        e = saturate(force_error_raw, -ERROR_LIMIT_RAW, ERROR_LIMIT_RAW)
        force = request_raw - e  # the measured force the error implies, 1 N
        prev = self.prev_force_raw if self.have_prev else force
        stalled = self.have_prev and request_raw != 0 and abs(force - prev) <= d.stall_n
        self.prev_force_raw, self.have_prev = force, 1
        if request_raw == 0:
            self.integ_acc = 0
        map_raw = self.map.step(e - (force - prev) * (1 << d.rate_shift))
        if -d.band_n <= e <= d.band_n or stalled:
            u = map_raw + round_shift(self.integ_acc, d.acc_frac)
            if -SUPPLY_LIMIT_RAW < u < SUPPLY_LIMIT_RAW or u < 0 < e or e < 0 < u:
                e_i = saturate(e, -d.band_n, d.band_n)
                self.integ_acc = saturate(self.integ_acc + e_i * (1 << d.ki_shift),
                                          -self._acc_max, self._acc_max)
        u = map_raw + round_shift(self.integ_acc, d.acc_frac)
        return saturate(u, -SUPPLY_LIMIT_RAW, SUPPLY_LIMIT_RAW)
