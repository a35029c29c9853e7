"""The integer fuzzy controller the ECU runs: table lookup and linear interpolation.

One step per 1 ms task cycle: clamp-force error raw in, motor voltage raw out. The
per-cycle path (:meth:`FixedFuzzyController.step`) uses Python ints only, each held
to the width declared below; a test inspects its source for float operations.

Quantities of the per-cycle path (rounding half away from zero, overflow saturates;
see :mod:`firmware_model.fixedpoint` for the Q notation). ``s`` = the spacing
exponent of the table region the input falls in (fine_log2 below split_raw, else
spacing_log2) and ``F`` = frac_bits (default design: see the JSON artifact).

=================  =========  =======  ==============================  ======================
quantity           format     LSB      range                           overflow / rounding
=================  =========  =======  ==============================  ======================
force_error_raw    Q31.0      1 N      int32, saturated to the input   saturate (universe)
                                       universe [input_min, input_max]
error_folded       Q31.0      1 N      [0, input_max] (odd tables)     none needed
table_index        UQ16.0     -        [0, len(table) - 2]             none needed
interp_frac        UQ0.s      2^-s     [0, 2^s - 1] / 2^s              none needed
table_entry        Q(31-F).F  0.01 V   int32                           rounded at build
                              / 2^F
interp_acc         Q(31-F-s)  0.01 V   int32, |acc| < 2^31 (checked    none (bound checked
                   .(F+s)     / 2^F+s  when the table is loaded)       at load)
voltage_raw        Q15.0      0.01 V   int16, saturated to +-2400      round acc >> (F+s)
                                       (valid +-24 V)                  half away; saturate
=================  =========  =======  ==============================  ======================
"""

from __future__ import annotations

from pathlib import Path

from firmware_model.fixedpoint import IntFormat, round_shift
from firmware_model.fuzzy_design import load_design
from firmware_model.fuzzy_tables import DEFAULT_TABLE_PATH, FuzzyTable, load_table
from firmware_model.scaling import FORCE_ERROR_LSB_N, VOLTAGE


def quantity_formats(table: FuzzyTable) -> dict[str, IntFormat]:
    """The declared width of every quantity of the per-cycle path for ``table``.

    ``s`` is the larger of the two region spacings (the worst case for the widths).
    """
    s, f = max(table.spacing_log2, table.fine_log2), table.frac_bits
    return {
        "force_error_raw": IntFormat("force_error_raw", 32, True, 0, FORCE_ERROR_LSB_N, "N"),
        "error_folded": IntFormat("error_folded", 32, True, 0, FORCE_ERROR_LSB_N, "N"),
        "table_index": IntFormat("table_index", 16, False, 0, 1.0, "-"),
        "interp_frac": IntFormat("interp_frac", s, False, s, 1.0, "-") if s > 0
        else IntFormat("interp_frac", 1, False, 0, 1.0, "-"),
        "table_entry": IntFormat("table_entry", 32, True, f, VOLTAGE.lsb, "V"),
        "interp_acc": IntFormat("interp_acc", 32, True, f + s, VOLTAGE.lsb, "V"),
        "voltage_raw": IntFormat("voltage_raw", 16, True, 0, VOLTAGE.lsb, "V"),
    }


class FixedFuzzyController:
    """Integer controller over a checked lookup table (raw protocol ``step(int) -> int``)."""

    def __init__(self, table: FuzzyTable) -> None:
        self.table = table
        self._values = table.values
        self._in_min = table.input_min_raw
        self._in_max = table.input_max_raw
        self._origin = table.origin_raw
        self._fold = table.fold_odd
        self._split = table.split_raw
        self._fine_base = table.fine_entries
        self._fine_shift = table.fine_log2
        self._fine_mask = (1 << table.fine_log2) - 1
        self._fine_out_shift = table.fine_log2 + table.frac_bits
        self._fine_half = (1 << self._fine_out_shift) >> 1
        self._shift = table.spacing_log2
        self._mask = (1 << table.spacing_log2) - 1
        self._out_shift = table.spacing_log2 + table.frac_bits
        self._out_half = (1 << self._out_shift) >> 1
        self._out_min = table.output_min_raw
        self._out_max = table.output_max_raw

    @classmethod
    def load(cls, path: str | Path | None = None, *,
             design_path: str | Path | None = None) -> FixedFuzzyController:
        """Load a table and check its CRC (InputError when corrupt).

        With ``path=None`` the packaged table is loaded and must also match the
        packaged design (or ``design_path``): a stale table is an InputError too.
        """
        expected = None
        if path is None or design_path is not None:
            expected = load_design(design_path).sha256()
        return cls(load_table(path if path is not None else DEFAULT_TABLE_PATH, expected))

    def step(self, force_error_raw: int) -> int:
        """One cycle: force error raw (int32, 1 N) -> voltage raw (int16, 0.01 V).

        Integer-only: saturate to the universe, fold the sign (odd tables), index the
        fine or the coarse region, interpolate in the int32 accumulator, round half away
        from zero, saturate to the valid voltage.
        """
        e = force_error_raw
        if e < self._in_min:
            e = self._in_min
        elif e > self._in_max:
            e = self._in_max
        negative = False
        if self._fold and e < 0:
            e = -e
            negative = True
        offset = e - self._origin
        if offset < self._split:
            shift = self._fine_shift
            index = offset >> shift
            frac = offset & self._fine_mask
            out_shift = self._fine_out_shift
            half = self._fine_half
        else:
            offset -= self._split
            shift = self._shift
            index = self._fine_base + (offset >> shift)
            frac = offset & self._mask
            out_shift = self._out_shift
            half = self._out_half
        values = self._values
        y0 = values[index]
        acc = (y0 << shift) + (values[index + 1] - y0) * frac
        if acc >= 0:
            v = (acc + half) >> out_shift
        else:
            v = -((half - acc) >> out_shift)
        if v < self._out_min:
            v = self._out_min
        elif v > self._out_max:
            v = self._out_max
        return -v if negative else v

    def trace(self, force_error_raw: int) -> dict[str, int]:
        """The same arithmetic as :meth:`step`, returning every intermediate.

        For the fixed-point report (observed ranges, saturation counts); a test pins
        ``trace(e)["voltage_raw"] == step(e)`` over the whole input range.
        """
        e = min(max(force_error_raw, self._in_min), self._in_max)
        input_saturated = int(e != force_error_raw)
        negative = self._fold and e < 0
        folded = -e if negative else e
        offset = folded - self._origin
        if offset < self._split:
            shift, index, frac = self._fine_shift, offset >> self._fine_shift, offset & self._fine_mask
        else:
            rest = offset - self._split
            shift, index, frac = self._shift, self._fine_base + (rest >> self._shift), rest & self._mask
        y0, y1 = self._values[index], self._values[index + 1]
        acc = (y0 << shift) + (y1 - y0) * frac
        unsat = round_shift(acc, shift + self.table.frac_bits)
        v = min(max(unsat, self._out_min), self._out_max)
        return {
            "force_error_raw": e,
            "input_saturated": input_saturated,
            "error_folded": folded,
            "table_index": index,
            "interp_frac": frac,
            "table_entry": y0,
            "interp_acc": acc,
            "voltage_unsaturated": unsat,
            "output_saturated": int(v != unsat),
            "voltage_raw": -v if negative else v,
        }
