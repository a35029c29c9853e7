"""A PI clamp-force controller with clamping anti-windup: float reference and integer ECU law.

    u_k = Kp e_k + I_k,   I_{k+1} = I_k + Ki T e_k   unless the command is saturated and
                                                      e_k drives it further (clamping),
    I = 0 while the request is 0 (the brake is open: nothing to hold),
    V_k = u_k saturated to the supply, +-20 V (:data:`SUPPLY_LIMIT_RAW`).

The gains are stored as the integer law's constants (:class:`PiGains`): Kp = kp_num /
2**kp_shift raw per N and Ki T = ki_num / 2**acc_frac raw per N and cycle. The float
reference computes with the same numbers in floating point; every product and sum of
the integer law is exact, so both give the same voltage raw until a saturation
(``tests/firmware_model/test_pi_control.py`` pins it). Default gains: Kp 0.00625 V/N,
Ki 0.1245 V/(N s) at T = 1 ms (the linear PI of issue 18).

Quantities of the integer path (:mod:`firmware_model.fixedpoint` notation; rounding
half away from zero, overflow saturates):

=================  =========  ==============  ======================  ====================
quantity           format     LSB             range                   overflow / rounding
=================  =========  ==============  ======================  ====================
force_error_raw    Q31.0      1 N             saturated to +-65535    saturate
request_raw        UQ16.0     1 N             0 .. 65535              none needed
p_term             Q31.0      0.01 V          +-65535 * kp_num >> s   round kp product >>
                                                                      kp_shift half away
integ_acc          Q(31-A).A  0.01 V / 2^A    +-SUPPLY_LIMIT_RAW << A saturate; exact sum
                              (A = acc_frac)  (+-8 192 000 at A=12)
voltage_raw        Q15.0      0.01 V          +-SUPPLY_LIMIT_RAW      round acc >> A half
                                              (+-20 V)                away; saturate
=================  =========  ==============  ======================  ====================
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from firmware_model.fixedpoint import round_shift, saturate
from firmware_model.scaling import SUPPLY_LIMIT_RAW, VOLTAGE

ERROR_LIMIT_RAW = 65_535  # |force error| the law uses, 1 N (the force signal's span)
CYCLE_S = 1e-3  # the ECU task period T


@dataclass(frozen=True)
class PiGains:
    """The PI law's integer constants (the float reference derives its gains from them)."""

    kp_num: int = 5
    kp_shift: int = 3
    ki_num: int = 51
    acc_frac: int = 12

    def __post_init__(self) -> None:
        for name, hi in (("kp_num", 1023), ("kp_shift", 16), ("ki_num", 1023), ("acc_frac", 16)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= hi:
                raise ValueError(f"PiGains.{name} = {value!r}: an integer in 0..{hi}")
        if ERROR_LIMIT_RAW * max(self.kp_num, self.ki_num) >= 1 << 31:
            raise ValueError("PiGains: error x gain overflows int32")
        if SUPPLY_LIMIT_RAW << self.acc_frac >= 1 << 31:
            raise ValueError("PiGains: integrator range overflows int32")

    @property
    def kp_v_per_n(self) -> float:
        return self.kp_num / (1 << self.kp_shift) * VOLTAGE.lsb

    @property
    def ki_v_per_n_s(self) -> float:
        return self.ki_num / (1 << self.acc_frac) * VOLTAGE.lsb / CYCLE_S


def _round_half_away(value: float) -> int:
    magnitude = int(math.floor(abs(value) + 0.5))
    return magnitude if value >= 0 else -magnitude


class FloatPiController:
    """The PI law in float (design-time reference); raw protocol with the request."""

    takes_request = True

    def __init__(self, gains: PiGains | None = None) -> None:
        self.gains = gains if gains is not None else PiGains()
        self.integral_v = 0.0

    def reset(self) -> None:
        self.integral_v = 0.0

    def step(self, force_error_raw: int, request_raw: int) -> int:
        g = self.gains
        limit_v = SUPPLY_LIMIT_RAW * VOLTAGE.lsb
        e_n = float(saturate(force_error_raw, -ERROR_LIMIT_RAW, ERROR_LIMIT_RAW))
        if request_raw == 0:
            self.integral_v = 0.0
        p_raw = _round_half_away(g.kp_v_per_n * e_n / VOLTAGE.lsb)
        u_raw = p_raw + _round_half_away(self.integral_v / VOLTAGE.lsb)
        if abs(u_raw) < SUPPLY_LIMIT_RAW or u_raw * e_n < 0.0:  # clamping anti-windup
            self.integral_v = min(max(self.integral_v + g.ki_v_per_n_s * CYCLE_S * e_n, -limit_v),
                                  limit_v)
        raw = p_raw + _round_half_away(self.integral_v / VOLTAGE.lsb)
        return saturate(raw, -SUPPLY_LIMIT_RAW, SUPPLY_LIMIT_RAW)


class FixedPiController:
    """The PI law on int32 words (the ECU implementation); see the module docstring."""

    takes_request = True

    def __init__(self, gains: PiGains | None = None) -> None:
        self.gains = gains if gains is not None else PiGains()
        g = self.gains
        self._acc_max = SUPPLY_LIMIT_RAW << g.acc_frac
        self._u_max = SUPPLY_LIMIT_RAW
        self.integ_acc = 0

    def reset(self) -> None:
        self.integ_acc = 0

    def step(self, force_error_raw: int, request_raw: int) -> int:
        g = self.gains
        e = saturate(force_error_raw, -ERROR_LIMIT_RAW, ERROR_LIMIT_RAW)
        if request_raw == 0:
            self.integ_acc = 0
        p = round_shift(e * g.kp_num, g.kp_shift)
        u = p + round_shift(self.integ_acc, g.acc_frac)
        if -self._u_max < u < self._u_max or u < 0 < e or e < 0 < u:  # clamping anti-windup
            self.integ_acc = saturate(self.integ_acc + e * g.ki_num, -self._acc_max, self._acc_max)
        u = p + round_shift(self.integ_acc, g.acc_frac)
        return saturate(u, -self._u_max, self._u_max)
