"""Build, write and load the integer lookup table of the fuzzy controller.

The build samples the float reference (:mod:`firmware_model.fuzzy_float`) at uniform
breakpoints of the raw clamp-force error and stores the voltage there with extra
fractional bits; the ECU interpolates linearly between breakpoints
(:mod:`firmware_model.fuzzy_fixed`).

Table layout (the quantities and their formats are declared in fuzzy_fixed):

* input saturation ``[input_min_raw, input_max_raw]`` (force error raw, 1 N): the
  input universe of the design, rounded inwards to whole newtons;
* ``fold_odd``: when the design is odd-symmetric the table covers ``[0, input_max_raw]``
  only and the ECU folds the sign (``f(-e) = -f(e)`` then holds exactly);
  otherwise it covers ``[input_min_raw, input_max_raw]``; ``origin_raw`` is the
  input of entry 0;
* two regions of uniform breakpoints (offsets from ``origin_raw``): a fine region
  ``[0, split_raw)`` with spacing ``2**fine_log2`` N (where the map bends most, near
  zero error) and a coarse region ``[split_raw, end]`` with spacing
  ``2**spacing_log2`` N; ``split_raw`` is 0 (one region) or a power of two. The build
  picks the split and the spacings (up to ``2**max_spacing_log2``) that give the
  fewest entries while the interpolation error stays within the design's
  ``interp_budget_lsb`` at every integer input;
* entries: voltage raw (0.01 V) * ``2**frac_bits``, rounded half away from zero, int32;
  the entries beyond ``input_max_raw`` hold the saturated value.

The artifact is written twice, as JSON (``fuzzy_table.json``, loaded by the model) and
as a C header (``fuzzy_table.h``, for the ECU and review). Both carry a CRC-32
(IEEE 802.3, as zlib.crc32) over the table's byte image: the little-endian int32
words ``version, input_min_raw, input_max_raw, origin_raw, fold_odd, split_raw,
fine_log2, spacing_log2, frac_bits, output_min_raw, output_max_raw, n_entries``
followed by the entries.
:func:`load_table` recomputes it and rejects a mismatch.
"""

from __future__ import annotations

import json
import math
import struct
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from firmware_model.errors import InputError
from firmware_model.table_file import check_crc32, read_table_doc
from firmware_model.fixedpoint import INT32_MAX, INT32_MIN
from firmware_model.fuzzy_design import FuzzyDesign
from firmware_model.fuzzy_float import FloatFuzzyController
from firmware_model.scaling import VOLTAGE

TABLE_FORMAT = "emb-hil-fuzzy-table"
TABLE_VERSION = 1
TABLES_DIR = Path(__file__).with_name("tables")
DEFAULT_TABLE_PATH = TABLES_DIR / "fuzzy_table.json"


@dataclass(frozen=True)
class FuzzyTable:
    """A built or loaded lookup table (all fields raw integers except the hash)."""

    input_min_raw: int
    input_max_raw: int
    origin_raw: int
    fold_odd: bool
    split_raw: int
    fine_log2: int
    spacing_log2: int
    frac_bits: int
    output_min_raw: int
    output_max_raw: int
    values: tuple[int, ...]
    design_sha256: str

    @property
    def header_words(self) -> tuple[int, ...]:
        return (TABLE_VERSION, self.input_min_raw, self.input_max_raw, self.origin_raw,
                int(self.fold_odd), self.split_raw, self.fine_log2, self.spacing_log2,
                self.frac_bits,
                self.output_min_raw, self.output_max_raw, len(self.values))

    def byte_image(self) -> bytes:
        """The bytes the CRC covers (see the module docstring)."""
        words = self.header_words + self.values
        return struct.pack(f"<{len(words)}i", *words)

    @property
    def crc32(self) -> int:
        return zlib.crc32(self.byte_image()) & 0xFFFFFFFF

    @property
    def fine_entries(self) -> int:
        """Entries of the fine region (the coarse region starts at this index)."""
        return self.split_raw >> self.fine_log2

    @property
    def span_raw(self) -> int:
        return self.input_max_raw - self.origin_raw

    def expected_entries(self) -> int:
        return self.fine_entries + ((self.span_raw - self.split_raw) >> self.spacing_log2) + 2

    def breakpoint_offsets(self) -> list[int]:
        """Input offset (from origin_raw) of every entry."""
        fine = [i << self.fine_log2 for i in range(self.fine_entries)]
        n_coarse = len(self.values) - self.fine_entries
        return fine + [self.split_raw + (i << self.spacing_log2) for i in range(n_coarse)]

    @property
    def size_bytes(self) -> int:
        """Storage of the entries in the ECU (int32 each)."""
        return 4 * len(self.values)


def _round_half_away(value: float) -> int:
    magnitude = int(math.floor(abs(value) + 0.5))
    return magnitude if value >= 0 else -magnitude


def reference_lsb(design: FuzzyDesign, lo_raw: int, hi_raw: int) -> np.ndarray:
    """Float reference voltage, in voltage LSB (0.01 V), at every integer in [lo, hi]."""
    ref = FloatFuzzyController(design)
    return np.array([ref.voltage_v(float(x)) for x in range(lo_raw, hi_raw + 1)]) / VOLTAGE.lsb


def interpolate_lsb(breakpoints_lsb: np.ndarray, offsets: np.ndarray, spacing_log2: int) -> np.ndarray:
    """Linear interpolation (real arithmetic) at ``offsets`` from entry 0."""
    index = offsets >> spacing_log2
    frac = (offsets & ((1 << spacing_log2) - 1)) / float(1 << spacing_log2)
    y0 = breakpoints_lsb[index]
    return y0 + (breakpoints_lsb[index + 1] - y0) * frac


def _coarsest_spacing(exact: np.ndarray, start: int, stop: int, max_log2: int,
                      budget: float) -> tuple[int, np.ndarray]:
    """Coarsest spacing over offsets [start, stop] of ``exact`` within ``budget``.

    Breakpoints beyond ``len(exact) - 1`` hold the saturated (last) value.
    """
    span = stop - start
    offsets = np.arange(span + 1, dtype=np.int64)
    last = len(exact) - 1
    for log2 in range(max_log2, -1, -1):
        if log2 > 0 and span < (1 << log2):
            continue
        at = np.minimum(start + (np.arange((span >> log2) + 2) << log2), last)
        err = interpolate_lsb(exact[at], offsets, log2) - exact[start:stop + 1]
        if np.max(np.abs(err)) <= budget or log2 == 0:
            return log2, err
    raise AssertionError("unreachable")  # pragma: no cover


def build_table(design: FuzzyDesign) -> tuple[FuzzyTable, dict[str, object]]:
    """Generate the table from ``design``; also return the build's error figures."""
    input_min = math.ceil(design.input.lo)
    input_max = math.floor(design.input.hi)
    if not (INT32_MIN < input_min < input_max < INT32_MAX):
        raise InputError(f"{design.source}: input universe does not fit the int32 error")
    fold = design.is_odd_symmetric()
    origin = 0 if fold else input_min
    span = input_max - origin
    exact = reference_lsb(design, origin, input_max)
    opts = design.table
    best = None
    # One region (split 0), or a fine region near zero error (odd tables only).
    splits = [0] + ([1 << k for k in range(3, 16) if (1 << k) < span] if fold else [])
    for split in splits:
        fine_log2, fine_err = 0, np.zeros(0)
        if split:
            fine_log2, fine_err = _coarsest_spacing(exact, 0, split, min(opts.max_spacing_log2,
                                                    split.bit_length() - 1), opts.interp_budget_lsb)
        coarse_log2, coarse_err = _coarsest_spacing(exact, split, span, opts.max_spacing_log2,
                                                    opts.interp_budget_lsb)
        entries = (split >> fine_log2) + ((span - split) >> coarse_log2) + 2
        if best is None or entries < best[0]:
            best = (entries, split, fine_log2, coarse_log2, np.concatenate([fine_err[:-1], coarse_err])
                    if split else coarse_err)
    _, split, fine_log2, coarse_log2, interp_err = best
    offsets = [i << fine_log2 for i in range(split >> fine_log2)]
    offsets += [split + (i << coarse_log2) for i in range(((span - split) >> coarse_log2) + 2)]
    breakpoints = exact[np.minimum(np.array(offsets), span)]
    scale = float(1 << opts.frac_bits)
    values = tuple(_round_half_away(v * scale) for v in breakpoints)
    table = FuzzyTable(input_min, input_max, origin, fold, split, fine_log2, coarse_log2,
                       opts.frac_bits, VOLTAGE.valid_min, VOLTAGE.valid_max, values,
                       design.sha256())
    _check_table(table, design.source)
    figures = {
        "split_n": split,
        "fine_spacing_n": 1 << fine_log2,
        "coarse_spacing_n": 1 << coarse_log2,
        "entries": len(values),
        "table_bytes": table.size_bytes,
        "interp_max_error_lsb": float(np.max(np.abs(interp_err))),
        "interp_rms_error_lsb": float(np.sqrt(np.mean(interp_err**2))),
    }
    return table, figures


def _check_table(table: FuzzyTable, source: str) -> None:
    """Structural invariants: the declared widths hold for every table entry."""
    span = table.span_raw
    if not all(0 <= v <= 12 for v in (table.spacing_log2, table.fine_log2, table.frac_bits)):
        raise InputError(f"{source}: spacing_log2 / fine_log2 / frac_bits out of range")
    split = table.split_raw
    if split < 0 or split >= span or (split and (split & (split - 1)
                                                  or split & ((1 << table.fine_log2) - 1))):
        raise InputError(f"{source}: split_raw must be 0 or a power of two below the span, "
                         "a multiple of the fine spacing")
    if not (table.input_min_raw < table.input_max_raw and span > 0):
        raise InputError(f"{source}: input range is empty")
    if table.origin_raw != (0 if table.fold_odd else table.input_min_raw):
        raise InputError(f"{source}: origin_raw does not match fold_odd")
    if table.fold_odd and table.input_min_raw != -table.input_max_raw:
        raise InputError(f"{source}: fold_odd needs a symmetric input range")
    if len(table.values) != table.expected_entries():
        raise InputError(f"{source}: table has {len(table.values)} entries, the range needs "
                         f"{table.expected_entries()}")
    if not (VOLTAGE.raw_min <= table.output_min_raw < table.output_max_raw <= VOLTAGE.raw_max):
        raise InputError(f"{source}: output range exceeds the int16 voltage signal")
    # The int32 accumulator (y0 << s) + (y1 - y0) * r needs 2 * max|y| * 2**s < 2**31.
    bound = max(abs(v) for v in table.values) << (max(table.spacing_log2, table.fine_log2) + 1)
    if bound > INT32_MAX:
        raise InputError(f"{source}: table entries overflow the int32 interpolation accumulator")


def table_to_json(table: FuzzyTable, figures: dict[str, object], design_source: str) -> str:
    doc = {
        "format": TABLE_FORMAT,
        "version": TABLE_VERSION,
        "generated_by": "emb-hil fuzzy build (firmware_model.fuzzy_tables.build_table)",
        "design_source": Path(design_source).name,
        "design_sha256": table.design_sha256,
        "input_min_raw": table.input_min_raw,
        "input_max_raw": table.input_max_raw,
        "origin_raw": table.origin_raw,
        "fold_odd": table.fold_odd,
        "split_raw": table.split_raw,
        "fine_log2": table.fine_log2,
        "spacing_log2": table.spacing_log2,
        "frac_bits": table.frac_bits,
        "output_min_raw": table.output_min_raw,
        "output_max_raw": table.output_max_raw,
        "units": {"input": "force error raw, 1 N", "values": f"voltage raw (0.01 V) * 2^{table.frac_bits}"},
        "build": figures,
        "crc32": f"0x{table.crc32:08X}",
        "values": "@VALUES@",
    }
    text = json.dumps(doc, indent=1)
    rows = ",\n  ".join(", ".join(str(v) for v in table.values[i:i + 16])
                        for i in range(0, len(table.values), 16))
    return text.replace('"@VALUES@"', "[\n  " + rows + "\n ]") + "\n"


def table_to_c_header(table: FuzzyTable, guard: str = "EMB_FUZZY_TABLE_H") -> str:
    """The table as a C99 header, with the interpolation step the ECU runs."""
    rows = []
    for start in range(0, len(table.values), 8):
        rows.append("    " + ", ".join(f"{v:8d}" for v in table.values[start:start + 8]) + ",")
    s, f, sf = table.spacing_log2, table.frac_bits, table.fine_log2
    return f"""\
/* Generated by `emb-hil fuzzy build` from the fuzzy design (sha256 {table.design_sha256[:16]}...).
 * Do not edit: rebuild instead. Python twin: firmware_model/fuzzy_fixed.py.
 *
 * Input:  clamp-force error raw, int32, LSB 1 N, saturated to [{table.input_min_raw}, {table.input_max_raw}].
 * Output: motor voltage raw, int16, LSB 0.01 V, saturated to [{table.output_min_raw}, {table.output_max_raw}].
 * Entries: voltage raw * 2^{f} (Q{31 - f}.{f} of 0.01 V), int32, at input offsets from {table.origin_raw} N
 * {"(odd-symmetric: the sign is folded) " if table.fold_odd else ""}of: 0, 2^{sf}, ... below {table.split_raw} N (fine region,
 * {table.fine_entries} entries), then {table.split_raw} N + k 2^{s} N (coarse region).
 * Interpolation accumulator: int32, (y0 << s) + (y1 - y0) * r, |acc| < 2^31 by construction.
 * Rounding: half away from zero. Overflow: saturation.
 * CRC-32 (IEEE) over little-endian int32 words: version, input_min, input_max, origin,
 * fold_odd, split, fine_log2, spacing_log2, frac_bits, output_min, output_max, n_entries,
 * entries[].
 */
#ifndef {guard}
#define {guard}

#include <stdint.h>

#define FUZZY_TABLE_VERSION      {TABLE_VERSION}
#define FUZZY_INPUT_MIN_RAW      ({table.input_min_raw})
#define FUZZY_INPUT_MAX_RAW      ({table.input_max_raw})
#define FUZZY_ORIGIN_RAW         ({table.origin_raw})
#define FUZZY_FOLD_ODD           {int(table.fold_odd)}
#define FUZZY_SPLIT_RAW          ({table.split_raw})
#define FUZZY_FINE_LOG2          {sf}
#define FUZZY_FINE_ENTRIES       {table.fine_entries}
#define FUZZY_SPACING_LOG2       {s}
#define FUZZY_FRAC_BITS          {f}
#define FUZZY_OUTPUT_MIN_RAW     ({table.output_min_raw})
#define FUZZY_OUTPUT_MAX_RAW     ({table.output_max_raw})
#define FUZZY_TABLE_LEN          {len(table.values)}
#define FUZZY_TABLE_CRC32        0x{table.crc32:08X}u

static const int32_t FUZZY_TABLE[FUZZY_TABLE_LEN] = {{
{chr(10).join(rows)}
}};

static inline int16_t fuzzy_step(int32_t force_error_raw)
{{
    int32_t e = force_error_raw;
    int32_t neg = 0;
    int32_t offset, index, frac, shift, y0, acc, half, v;
    if (e < FUZZY_INPUT_MIN_RAW) e = FUZZY_INPUT_MIN_RAW;
    if (e > FUZZY_INPUT_MAX_RAW) e = FUZZY_INPUT_MAX_RAW;
#if FUZZY_FOLD_ODD
    if (e < 0) {{ e = -e; neg = 1; }}
#endif
    offset = e - FUZZY_ORIGIN_RAW;
    if (offset < FUZZY_SPLIT_RAW) {{
        shift = FUZZY_FINE_LOG2;
        index = offset >> FUZZY_FINE_LOG2;
        frac = offset & (((int32_t)1 << FUZZY_FINE_LOG2) - 1);
    }} else {{
        shift = FUZZY_SPACING_LOG2;
        offset -= FUZZY_SPLIT_RAW;
        index = FUZZY_FINE_ENTRIES + (offset >> FUZZY_SPACING_LOG2);
        frac = offset & (((int32_t)1 << FUZZY_SPACING_LOG2) - 1);
    }}
    y0 = FUZZY_TABLE[index];
    acc = (int32_t)((uint32_t)y0 << shift) + (FUZZY_TABLE[index + 1] - y0) * frac;
    shift += FUZZY_FRAC_BITS;
    half = shift > 0 ? ((int32_t)1 << (shift - 1)) : 0;
    v = acc >= 0 ? (acc + half) >> shift : -((half - acc) >> shift);
    if (v < FUZZY_OUTPUT_MIN_RAW) v = FUZZY_OUTPUT_MIN_RAW;
    if (v > FUZZY_OUTPUT_MAX_RAW) v = FUZZY_OUTPUT_MAX_RAW;
    return (int16_t)(neg ? -v : v);
}}

#endif /* {guard} */
"""


def write_table(table: FuzzyTable, figures: dict[str, object], design_source: str,
                json_path: str | Path = DEFAULT_TABLE_PATH) -> tuple[Path, Path]:
    """Write the JSON artifact and the C header beside it (``.h`` suffix)."""
    json_path = Path(json_path)
    header_path = json_path.with_suffix(".h")
    json_path.parent.mkdir(parents=True, exist_ok=True)
    json_path.write_text(table_to_json(table, figures, design_source), encoding="utf-8")
    guard = "EMB_" + "".join(ch if ch.isalnum() else "_" for ch in header_path.name.upper())
    header_path.write_text(table_to_c_header(table, guard), encoding="utf-8")
    return json_path, header_path


_INT_FIELDS = ("input_min_raw", "input_max_raw", "origin_raw", "split_raw", "fine_log2",
               "spacing_log2", "frac_bits", "output_min_raw", "output_max_raw")


def load_table(path: str | Path | None = None, expected_design_sha256: str | None = None) -> FuzzyTable:
    """Read a JSON table, check its structure and CRC (and design hash, if given)."""
    path = Path(path) if path is not None else DEFAULT_TABLE_PATH
    doc = read_table_doc(path, "table", TABLE_FORMAT, TABLE_VERSION, _INT_FIELDS)
    values = doc["values"]
    if not all(INT32_MIN <= v <= INT32_MAX for v in values):
        raise InputError(f"{path}: a table entry does not fit int32")
    if type(doc.get("fold_odd")) is not bool or not isinstance(doc.get("design_sha256"), str):
        raise InputError(f"{path}: fold_odd must be a boolean and design_sha256 a string")
    table = FuzzyTable(*(doc[k] for k in _INT_FIELDS[:3]), doc["fold_odd"],
                       *(doc[k] for k in _INT_FIELDS[3:]), tuple(values), doc["design_sha256"])
    check_crc32(path, doc, table.crc32)
    _check_table(table, str(path))
    if expected_design_sha256 is not None and table.design_sha256 != expected_design_sha256:
        raise InputError(f"{path}: table was built from a different design "
                         "(run `emb-hil fuzzy build`)")
    return table
