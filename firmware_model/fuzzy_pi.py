"""The integer two-input fuzzy PI the ECU runs: a 2-D table with bilinear interpolation.

    z_k = Ki T sum e     (V; integrates only while |e_k| <= band_n, not while the command
                          is at the supply limit and e_k drives it further: clamping;
                          held to +-20 V; 0 while the request is 0)
    V_k = surface(e_k, z_k) saturated to the supply, +-20 V (SUPPLY_LIMIT_RAW)

``surface`` is the product-sum-gravity inference of :mod:`firmware_model.fuzzy_pi_design`
(float reference :mod:`firmware_model.fuzzy_pi_float`), stored as the table of
:mod:`firmware_model.fuzzy_pi_table`: within 1 output LSB of the float surface at every
raw input pair (tests/firmware_model/test_fuzzy_pi_table.py checks all of them).
Why the position form (inputs e and its integral) and the numbers: the design TOML.

Quantities of the per-cycle path (:mod:`firmware_model.fixedpoint` notation; rounding
half away from zero, overflow saturates). ``A`` = acc_frac, ``F`` = frac_bits, ``se`` /
``sz`` = log2 of the width of the error / integral cell the input falls in (<= the
design's max_cell_log2; the packaged values are in the design TOML):

=================  ===========  ===============  =======================  =====================
quantity           format       LSB              range                    overflow / rounding
=================  ===========  ===============  =======================  =====================
force_error_raw    Q31.0        1 N              saturated to +-65535     saturate
integ_acc          Q(31-A).A    0.01 V / 2^A     +-SUPPLY_LIMIT_RAW << A  saturate; increment
                                                                          e * ki_num exact
                                                                          (|e| <= band_n)
integral_raw       Q15.0        0.01 V           +-SUPPLY_LIMIT_RAW       round acc >> A half
                                                                          away
table input e, z   Q31.0        1 N, 0.01 V      saturated to the first   saturate (outermost
                                                 and last breakpoints     sets saturate)
cell_index         UQ16.0       -                [0, n_breakpoints - 2]   none needed
cell_frac          UQ0.se/.sz   2^-se, 2^-sz     [0, 2^s - 1] / 2^s       none needed
table_entry        Q(31-F).F    0.01 V / 2^F     +-2400 << F              rounded at build
interp_acc         Q(31-F-se-   0.01 V /         < 2^31 (checked at       none (bound checked
                   sz).(F+se+   2^(F+se+sz)      load: 2400 << F+se+sz)   at load)
                   sz)
voltage_raw        Q15.0        0.01 V           +-SUPPLY_LIMIT_RAW       round acc >> F+se+sz
                                                 (+-20 V)                 half away; saturate
=================  ===========  ===============  =======================  =====================
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from firmware_model.fixedpoint import INT32_MAX, round_shift, saturate
from firmware_model.fuzzy_pi_design import FuzzyPiDesign, load_pi_design
from firmware_model.fuzzy_pi_table import FuzzyPiTable, load_pi_table
from firmware_model.scaling import SUPPLY_LIMIT_RAW

ERROR_LIMIT_RAW = 65_535  # |force error| the law uses, 1 N (the force signal's span)


class FuzzyPiLookup:
    """The table's integer bilinear interpolation: (error raw, integral raw) -> voltage raw."""

    def __init__(self, table: FuzzyPiTable) -> None:
        self.table = table
        self._values = table.values
        self._n_z = len(table.integral_bp_raw)
        self._bp_e, self._bp_z = table.error_bp_raw, table.integral_bp_raw
        self._log2_e, self._log2_z = table.error_cell_log2, table.integral_cell_log2
        self._frac = table.frac_bits

    @staticmethod
    def _cell(bp: tuple[int, ...], x: int) -> tuple[int, int]:
        """(cell index, offset in the cell) of ``x`` saturated to [bp[0], bp[-1]]
        (binary search; the last breakpoint falls in the last cell at its full width)."""
        lo, hi = 0, len(bp) - 2
        if x <= bp[0]:
            return 0, 0
        if x >= bp[-1]:
            return hi, bp[-1] - bp[hi]
        while lo < hi:  # bp[lo] <= x < bp[hi + 1]
            mid = (lo + hi + 1) >> 1
            if bp[mid] <= x:
                lo = mid
            else:
                hi = mid - 1
        return lo, x - bp[lo]

    def voltage_raw(self, error_raw: int, integral_raw: int) -> int:
        """The interpolated surface, rounded half away from zero to 0.01 V (not saturated)."""
        i, fx = self._cell(self._bp_e, error_raw)
        j, fz = self._cell(self._bp_z, integral_raw)
        se, sz = self._log2_e[i], self._log2_z[j]
        v, n_z = self._values, self._n_z
        row0, row1 = i * n_z + j, (i + 1) * n_z + j
        wz0 = (1 << sz) - fz
        acc = ((v[row0] * wz0 + v[row0 + 1] * fz) * ((1 << se) - fx)
               + (v[row1] * wz0 + v[row1 + 1] * fz) * fx)
        return round_shift(acc, se + sz + self._frac)

    def voltage_raw_array(self, error_raw: np.ndarray, integral_raw: np.ndarray) -> np.ndarray:
        """Vectorised twin of :meth:`voltage_raw` (broadcasting int arrays, int64 inside;
        AssertionError if an accumulator leaves int32)."""
        e = np.asarray(error_raw, dtype=np.int64)
        z = np.asarray(integral_raw, dtype=np.int64)
        bp_e, bp_z = np.array(self._bp_e, dtype=np.int64), np.array(self._bp_z, dtype=np.int64)
        e = np.clip(e, bp_e[0], bp_e[-1])
        z = np.clip(z, bp_z[0], bp_z[-1])
        i = np.clip(np.searchsorted(bp_e, e, side="right") - 1, 0, len(bp_e) - 2)
        j = np.clip(np.searchsorted(bp_z, z, side="right") - 1, 0, len(bp_z) - 2)
        fx, fz = e - bp_e[i], z - bp_z[j]
        se = np.array(self._log2_e, dtype=np.int64)[i]
        sz = np.array(self._log2_z, dtype=np.int64)[j]
        flat = np.array(self._values, dtype=np.int64)
        k00 = i * self._n_z + j
        k10 = k00 + self._n_z
        wz0, wx0 = (1 << sz) - fz, (1 << se) - fx
        acc = ((flat.take(k00) * wz0 + flat.take(k00 + 1) * fz) * wx0
               + (flat.take(k10) * wz0 + flat.take(k10 + 1) * fz) * fx)
        assert np.all(np.abs(acc) <= INT32_MAX), "interpolation accumulator overflows int32"
        shift = se + sz + self._frac
        half = (np.int64(1) << shift) >> 1
        return np.where(acc >= 0, (acc + half) >> shift, -((half - acc) >> shift))


class FixedFuzzyPiController:
    """The fuzzy PI law on int32 words over the checked table (raw protocol with the request)."""

    takes_request = True

    def __init__(self, design: FuzzyPiDesign | None = None, table: FuzzyPiTable | None = None) -> None:
        self.design = design if design is not None else load_pi_design()
        self.lookup = FuzzyPiLookup(table if table is not None
                                    else load_pi_table(None, self.design.sha256()))
        integ = self.design.integrator
        self._ki, self._acc_frac, self._band = integ.ki_num, integ.acc_frac, integ.band_n
        self._acc_max = SUPPLY_LIMIT_RAW << self._acc_frac
        if self._acc_max > INT32_MAX or self._band * self._ki + self._acc_max > INT32_MAX:
            raise ValueError("fuzzy PI integrator constants overflow int32")
        self.reset()

    @classmethod
    def load(cls, path: str | Path | None = None, *,
             design_path: str | Path | None = None) -> FixedFuzzyPiController:
        """The design (packaged or ``design_path``) and its table (packaged or ``path``);
        InputError for a corrupt table or one built from another design."""
        design = load_pi_design(design_path)
        return cls(design, load_pi_table(path, design.sha256()))

    def reset(self) -> None:
        self.integ_acc = 0

    def step(self, force_error_raw: int, request_raw: int) -> int:
        """One cycle: force error raw (1 N), request raw (1 N) -> voltage raw (0.01 V)."""
        e = saturate(force_error_raw, -ERROR_LIMIT_RAW, ERROR_LIMIT_RAW)
        lookup = self.lookup.voltage_raw
        if request_raw == 0:  # the brake is open: nothing to hold
            self.integ_acc = 0
        elif -self._band <= e <= self._band:
            u = lookup(e, round_shift(self.integ_acc, self._acc_frac))
            if -SUPPLY_LIMIT_RAW < u < SUPPLY_LIMIT_RAW or u < 0 < e or e < 0 < u:
                self.integ_acc = saturate(self.integ_acc + e * self._ki, -self._acc_max,
                                          self._acc_max)
        u = lookup(e, round_shift(self.integ_acc, self._acc_frac))
        return saturate(u, -SUPPLY_LIMIT_RAW, SUPPLY_LIMIT_RAW)
