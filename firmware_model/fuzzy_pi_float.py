"""Float reference of the two-input fuzzy PI: product-sum-gravity inference, vectorised.

The inference exactly as the design states it (:mod:`firmware_model.fuzzy_pi_design`):
each input's membership in its seven triangular sets (shoulders NB and PB saturate), the
firing strength of rule (i, j) the product ``mu_i(e) nu_j(z)``, the output the weighted
average ``sum_ij w_ij c_ij / sum_ij w_ij`` of the singleton consequents ``c_ij``. Because
the sets are partitions of unity the denominator is 1 and at most four rules fire, so the
surface is bilinear on every cell between neighbouring peaks; nothing here relies on
that (the integer table does, and the exhaustive test checks it against this code).

:class:`FloatFuzzyPiController` is the closed-loop law on this surface with a float
integral (the design-time oracle of :class:`firmware_model.fuzzy_pi.FixedFuzzyPiController`).
"""

from __future__ import annotations

import math

import numpy as np

from firmware_model.fixedpoint import saturate
from firmware_model.fuzzy_pi_design import CYCLE_S, FuzzyPiDesign, load_pi_design
from firmware_model.scaling import SUPPLY_LIMIT_RAW, VOLTAGE

ERROR_LIMIT_RAW = 65_535  # |force error| the law uses, 1 N (the force signal's span)


def memberships(x: np.ndarray, peaks: tuple[float, ...]) -> np.ndarray:
    """Membership of every ``x`` in the seven sets, shape ``x.shape + (7,)``.

    Set k rises from peak k-1 to 1 at peak k and falls to 0 at peak k+1; NB is 1 left
    of its peak and PB right of its peak.
    """
    x = np.asarray(x, dtype=np.float64)[..., None]
    p = np.asarray(peaks, dtype=np.float64)
    left = np.concatenate([[-np.inf], p[:-1]])
    right = np.concatenate([p[1:], [np.inf]])
    with np.errstate(invalid="ignore"):
        rising = np.where(np.isinf(left), 1.0, (x - left) / (p - left))
        falling = np.where(np.isinf(right), 1.0, (right - x) / (right - p))
    return np.clip(np.minimum(rising, falling), 0.0, 1.0)


def surface_grid_v(design: FuzzyPiDesign, error_n: np.ndarray, integral_v: np.ndarray) -> np.ndarray:
    """Output (V) at every pair of ``error_n`` (1-D, N) x ``integral_v`` (1-D, V): shape
    ``(len(error_n), len(integral_v))`` (rule sums as matrix products)."""
    mu = memberships(error_n, design.error.peaks)
    nu = memberships(integral_v, design.integral.peaks)
    c = np.asarray(design.consequents_v(), dtype=np.float64)
    return (mu @ c @ nu.T) / np.outer(mu.sum(axis=1), nu.sum(axis=1))


def surface_v(design: FuzzyPiDesign, error_n: np.ndarray, integral_v: np.ndarray) -> np.ndarray:
    """Output (V) at the element-wise pairs of ``error_n`` (N) and ``integral_v`` (V)."""
    mu = memberships(error_n, design.error.peaks)
    nu = memberships(integral_v, design.integral.peaks)
    c = np.asarray(design.consequents_v(), dtype=np.float64)
    num = np.einsum("...i,ij,...j->...", mu, c, nu)
    return num / (mu.sum(axis=-1) * nu.sum(axis=-1))


def _round_half_away(value: float) -> int:
    magnitude = int(math.floor(abs(value) + 0.5))
    return magnitude if value >= 0 else -magnitude


class FloatFuzzyPiController:
    """The fuzzy PI law in float: u = surface(e, z), z = Ki * integral of e (V).

    Same structure as the integer law: z integrates only while |e| <= band_n and not
    while the command is at the supply limit with e driving it further (clamping), z is
    held to the supply limit, z = 0 while the request is 0, V saturated to +-20 V.
    """

    takes_request = True

    def __init__(self, design: FuzzyPiDesign | None = None) -> None:
        self.design = design if design is not None else load_pi_design()
        self.reset()

    def reset(self) -> None:
        self.integral_v = 0.0

    def _u_raw(self, e_n: float) -> int:
        return _round_half_away(float(surface_v(self.design, e_n, self.integral_v)) / VOLTAGE.lsb)

    def step(self, force_error_raw: int, request_raw: int) -> int:
        integ = self.design.integrator
        e_n = float(saturate(force_error_raw, -ERROR_LIMIT_RAW, ERROR_LIMIT_RAW))
        if request_raw == 0:  # the brake is open: nothing to hold
            self.integral_v = 0.0
        elif abs(e_n) <= integ.band_n:
            u_raw = self._u_raw(e_n)
            if abs(u_raw) < SUPPLY_LIMIT_RAW or u_raw * e_n < 0.0:  # clamping anti-windup
                limit_v = SUPPLY_LIMIT_RAW * VOLTAGE.lsb
                self.integral_v = min(max(self.integral_v + integ.ki_v_per_n_s * CYCLE_S * e_n,
                                          -limit_v), limit_v)
        return saturate(self._u_raw(e_n), -SUPPLY_LIMIT_RAW, SUPPLY_LIMIT_RAW)
