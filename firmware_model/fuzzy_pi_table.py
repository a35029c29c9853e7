"""Build, write and load the fuzzy PI's integer 2-D lookup table.

The surface of the design (:mod:`firmware_model.fuzzy_pi_float`) is bilinear on every
cell between neighbouring peaks of the two inputs. The table samples it at breakpoints
that contain every peak and split each peak-to-peak interval into cells whose widths are
powers of two (largest first, none wider than ``2**max_cell_log2`` raw): bilinear
interpolation on such a sub-cell of a bilinear patch is exact, so the integer lookup
(:mod:`firmware_model.fuzzy_pi`) differs from the float surface only by the rounding of
the entries (<= 1/2 entry LSB) and of the result (<= 1/2 output LSB), and the power-of-two
widths make the interpolation weights shifts and masks.

Layout: breakpoints of the error (raw 1 N) and of the integral (raw 0.01 V), both
strictly increasing, the first and last being the outermost peaks (the inputs saturate
there); entries row-major, ``values[i * n_integral + j]`` = surface at (error bp i,
integral bp j) as voltage raw (0.01 V) * ``2**frac_bits``, rounded half away from zero,
int32. The artifact is JSON (``tables/fuzzy_pi_table.json``; the conventions of
:mod:`firmware_model.table_file`) with a CRC-32 (IEEE 802.3, as zlib.crc32) over the
little-endian int32 words ``version, frac_bits, n_error, n_integral, error breakpoints,
integral breakpoints, values``.

Build: ``python -m firmware_model.fuzzy_pi_table`` (``--check``: exit 1 when the stored
table differs from a rebuild).
"""

from __future__ import annotations

import argparse
import json
import struct
import sys
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from firmware_model.errors import InputError
from firmware_model.fixedpoint import INT32_MAX, INT32_MIN
from firmware_model.fuzzy_pi_design import FuzzyPiDesign, load_pi_design
from firmware_model.fuzzy_pi_float import surface_grid_v
from firmware_model.scaling import VOLTAGE
from firmware_model.table_file import check_crc32, read_table_doc

TABLE_FORMAT = "emb-hil-fuzzy-pi-table"
TABLE_VERSION = 1
DEFAULT_PI_TABLE_PATH = Path(__file__).with_name("tables") / "fuzzy_pi_table.json"
MAX_CELL_LOG2 = 12


@dataclass(frozen=True)
class FuzzyPiTable:
    """A built or loaded table (raw integers, and the hash of the design it came from)."""

    frac_bits: int
    error_bp_raw: tuple[int, ...]
    integral_bp_raw: tuple[int, ...]
    values: tuple[int, ...]
    design_sha256: str

    @property
    def error_cell_log2(self) -> tuple[int, ...]:
        """log2 of each error cell's width (cell i: [bp i, bp i+1])."""
        return _cell_log2(self.error_bp_raw)

    @property
    def integral_cell_log2(self) -> tuple[int, ...]:
        return _cell_log2(self.integral_bp_raw)

    def byte_image(self) -> bytes:
        words = (TABLE_VERSION, self.frac_bits, len(self.error_bp_raw), len(self.integral_bp_raw),
                 *self.error_bp_raw, *self.integral_bp_raw, *self.values)
        return struct.pack(f"<{len(words)}i", *words)

    @property
    def crc32(self) -> int:
        return zlib.crc32(self.byte_image()) & 0xFFFFFFFF

    def grid(self) -> np.ndarray:
        """The entries as an (n_error, n_integral) int64 array."""
        return np.array(self.values, dtype=np.int64).reshape(len(self.error_bp_raw),
                                                             len(self.integral_bp_raw))


def _cell_log2(bp: tuple[int, ...]) -> tuple[int, ...]:
    widths = [b - a for a, b in zip(bp, bp[1:])]
    return tuple(w.bit_length() - 1 if w > 0 and w & (w - 1) == 0 else -1 for w in widths)


def breakpoints(peaks_raw: tuple[int, ...], max_cell_log2: int) -> tuple[int, ...]:
    """The peaks, each interval between them split into power-of-two cells, largest first,
    none wider than ``2**max_cell_log2``."""
    points = [peaks_raw[0]]
    for a, b in zip(peaks_raw, peaks_raw[1:]):
        x = a
        while x < b:
            rest = b - x
            step = min(1 << (rest.bit_length() - 1), 1 << max_cell_log2)
            x += step
            points.append(x)
    return tuple(points)


def _round_half_away(values: np.ndarray) -> np.ndarray:
    return np.sign(values) * np.floor(np.abs(values) + 0.5)


def build_pi_table(design: FuzzyPiDesign) -> FuzzyPiTable:
    """The table of ``design`` (InputError when its widths would overflow int32)."""
    opts = design.table
    bp_e = breakpoints(design.error.peaks_raw, opts.error_max_cell_log2)
    bp_z = breakpoints(design.integral.peaks_raw, opts.integral_max_cell_log2)
    exact_lsb = surface_grid_v(design, np.array(bp_e, dtype=np.float64) * design.error.raw_lsb,
                               np.array(bp_z, dtype=np.float64) * design.integral.raw_lsb) / VOLTAGE.lsb
    values = _round_half_away(exact_lsb * (1 << opts.frac_bits)).astype(np.int64)
    table = FuzzyPiTable(opts.frac_bits, bp_e, bp_z, tuple(int(v) for v in values.ravel()),
                         design.sha256())
    check_pi_table(table, design.source)
    return table


def check_pi_table(table: FuzzyPiTable, source: str) -> None:
    """Structural invariants; the int32 interpolation accumulator
    ``sum y * weight_e * weight_z`` needs ``max|y| * 2**(se + sz) < 2**31``."""
    for name, bp in (("error", table.error_bp_raw), ("integral", table.integral_bp_raw)):
        if len(bp) < 2 or any(not (INT32_MIN < b < INT32_MAX) for b in bp):
            raise InputError(f"{source}: {name} breakpoints must be at least two int32 values")
        if any(not 0 <= s <= MAX_CELL_LOG2 for s in _cell_log2(bp)):
            raise InputError(f"{source}: {name} cells must be increasing powers of two "
                             f"up to 2^{MAX_CELL_LOG2}")
    if not 0 <= table.frac_bits <= 8:
        raise InputError(f"{source}: frac_bits must be 0..8")
    if len(table.values) != len(table.error_bp_raw) * len(table.integral_bp_raw):
        raise InputError(f"{source}: {len(table.values)} entries, the breakpoints need "
                         f"{len(table.error_bp_raw) * len(table.integral_bp_raw)}")
    limit = VOLTAGE.valid_max << table.frac_bits
    if any(abs(v) > limit for v in table.values):
        raise InputError(f"{source}: an entry exceeds the valid voltage (+-{VOLTAGE.valid_max} raw)")
    shift = max(table.error_cell_log2) + max(table.integral_cell_log2)
    if limit << shift > INT32_MAX:
        raise InputError(f"{source}: entries x 2^{shift} overflow the int32 accumulator "
                         "(narrower cells or fewer frac_bits)")


def table_to_json(table: FuzzyPiTable, design_source: str) -> str:
    doc = {
        "format": TABLE_FORMAT,
        "version": TABLE_VERSION,
        "generated_by": "python -m firmware_model.fuzzy_pi_table",
        "design_source": Path(design_source).name,
        "design_sha256": table.design_sha256,
        "frac_bits": table.frac_bits,
        "units": {"error_breakpoints_raw": "force error raw, 1 N",
                  "integral_breakpoints_raw": "integral voltage raw, 0.01 V",
                  "values": f"voltage raw (0.01 V) * 2^{table.frac_bits}, row-major "
                            "[error][integral]"},
        "error_breakpoints_raw": "@E@",
        "integral_breakpoints_raw": "@Z@",
        "crc32": f"0x{table.crc32:08X}",
        "values": "@VALUES@",
    }
    text = json.dumps(doc, indent=1)
    n_z = len(table.integral_bp_raw)
    rows = ",\n  ".join(", ".join(str(v) for v in table.values[i:i + n_z])
                        for i in range(0, len(table.values), n_z))
    text = text.replace('"@E@"', json.dumps(list(table.error_bp_raw)))
    text = text.replace('"@Z@"', json.dumps(list(table.integral_bp_raw)))
    return text.replace('"@VALUES@"', "[\n  " + rows + "\n ]") + "\n"


def load_pi_table(path: str | Path | None = None,
                  expected_design_sha256: str | None = None) -> FuzzyPiTable:
    """Read a JSON table; check structure, CRC and (if given) the design hash."""
    path = Path(path) if path is not None else DEFAULT_PI_TABLE_PATH
    doc = read_table_doc(path, "fuzzy PI table", TABLE_FORMAT, TABLE_VERSION, ("frac_bits",))
    bps = []
    for key in ("error_breakpoints_raw", "integral_breakpoints_raw"):
        bp = doc.get(key)
        if not isinstance(bp, list) or not all(type(b) is int for b in bp):
            raise InputError(f"{path}: {key} must be a list of integers")
        bps.append(tuple(bp))
    if not isinstance(doc.get("design_sha256"), str):
        raise InputError(f"{path}: design_sha256 must be a string")
    if not all(INT32_MIN <= v <= INT32_MAX for v in doc["values"]):
        raise InputError(f"{path}: a table entry does not fit int32")
    table = FuzzyPiTable(doc["frac_bits"], bps[0], bps[1], tuple(doc["values"]), doc["design_sha256"])
    check_crc32(path, doc, table.crc32)
    check_pi_table(table, str(path))
    if expected_design_sha256 is not None and table.design_sha256 != expected_design_sha256:
        raise InputError(f"{path}: table was built from a different design "
                         "(run `python -m firmware_model.fuzzy_pi_table`)")
    return table


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m firmware_model.fuzzy_pi_table",
                                     description="Build the fuzzy PI lookup table from its design.")
    parser.add_argument("--design", help="design TOML (default: the packaged one)")
    parser.add_argument("--out", default=str(DEFAULT_PI_TABLE_PATH), help="JSON table to write")
    parser.add_argument("--check", action="store_true",
                        help="write nothing; exit 1 when --out differs from a rebuild")
    args = parser.parse_args(argv)
    try:
        design = load_pi_design(args.design)
        text = table_to_json(build_pi_table(design), design.source)
    except InputError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    out = Path(args.out)
    if args.check:
        same = out.is_file() and out.read_text(encoding="utf-8") == text
        print(f"{out}: {'up to date' if same else 'differs from a rebuild'}")
        return 0 if same else 1
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text, encoding="utf-8")
    print(f"{out}: written")
    return 0


if __name__ == "__main__":  # pragma: no cover - the build entry
    sys.exit(main())
