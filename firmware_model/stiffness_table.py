"""The brake's stiffness curve as an integer calibration table: spindle position -> force.

Used by the ECU's model-based plausibility check of the clamp-force sensor
(:class:`firmware_model.ecu.EcuTask`): the spindle position of CORNER_MotorState
(``MotorState_SpindlePos``, raw int16, 0.1 um LSB, +-3 mm) implies a clamp force
through the pad/caliper stiffness; a measured force far from it is implausible.

Build: an offline calibration step outside the ECU (:mod:`plant.calibration`, which
evaluates the plant's own pad law) writes the table; the ECU only reads it.

Table layout (all raw integers):

* ``origin_raw`` (0.1 um): position of entry 0, a multiple of the spacing at or
  below the pad gap (entry 0 is 0 N: the released brake);
* ``spacing_log2``: breakpoints every ``2**spacing_log2`` raw;
* entries: force raw (1 N, uint16 range) at ``origin_raw + i * 2**spacing_log2``;
  the last entry is the first one at 50 000 N.

Lookup (integer only, :meth:`StiffnessTable.force_raw`): positions below the origin
give entry 0, beyond the last breakpoint the last entry; in between, linear
interpolation with round-half-up: ``v[i] + ((v[i+1] - v[i]) * f + 2**(s-1)) >> s``
with ``f`` the offset in the segment; |product| < 50 000 * 2**s, far inside int32.

Artifact: ``firmware_model/tables/stiffness_table.json`` with a CRC-32 (zlib.crc32)
over the little-endian int32 words ``version, origin_raw, spacing_log2, n_entries``
followed by the entries, and the SHA-256 of the parameter file it was built from.
:func:`load_table` rejects a bad structure or a CRC mismatch (``InputError``); a test
rebuilds the table from the packaged parameter file and compares it entry by entry.
Regenerate with ``python -m plant.calibration``.
"""

from __future__ import annotations

import functools
import json
import struct
import zlib
from dataclasses import dataclass
from pathlib import Path

from firmware_model.errors import InputError
from firmware_model.table_file import check_crc32, read_table_doc
from firmware_model.scaling import CLAMP_FORCE

TABLE_FORMAT = "emb-hil-stiffness-table"
TABLE_VERSION = 1
SPINDLE_LSB_M = 1e-7  # MotorState_SpindlePos: 0.1 um per raw count (dbc/emb.dbc)
SPINDLE_RAW_MIN, SPINDLE_RAW_MAX = -30_000, 30_000  # +-3 mm, the signal's valid range
MAX_SPACING_LOG2 = 6  # coarsest spacing tried: 64 raw = 6.4 um
INTERP_BUDGET_N = 64  # largest |interpolated - exact law| allowed at an integer position
DEFAULT_TABLE_PATH = Path(__file__).with_name("tables") / "stiffness_table.json"


@dataclass(frozen=True)
class StiffnessTable:
    """Spindle position raw (0.1 um) -> clamp force raw (1 N); see the module docstring."""

    origin_raw: int
    spacing_log2: int
    values: tuple[int, ...]
    params_sha256: str

    @property
    def byte_image(self) -> bytes:
        words = (TABLE_VERSION, self.origin_raw, self.spacing_log2, len(self.values), *self.values)
        return struct.pack(f"<{len(words)}i", *words)

    @property
    def crc32(self) -> int:
        return zlib.crc32(self.byte_image) & 0xFFFFFFFF

    @property
    def end_raw(self) -> int:
        """Position of the last breakpoint (0.1 um)."""
        return self.origin_raw + ((len(self.values) - 1) << self.spacing_log2)

    def force_raw(self, spindle_raw: int) -> int:
        """Force (1 N) the stiffness curve gives at ``spindle_raw`` (0.1 um); integer only."""
        values = self.values
        if spindle_raw <= self.origin_raw:
            return values[0]
        if spindle_raw >= self.end_raw:
            return values[-1]
        offset = spindle_raw - self.origin_raw
        s = self.spacing_log2
        i = offset >> s
        frac = offset & ((1 << s) - 1)
        lo = values[i]
        return lo + (((values[i + 1] - lo) * frac + (1 << (s - 1))) >> s)


def check_table(table: StiffnessTable, source: str) -> None:
    if not 1 <= table.spacing_log2 <= 10:
        raise InputError(f"{source}: spacing_log2 {table.spacing_log2} outside 1..10")
    if len(table.values) < 2:
        raise InputError(f"{source}: at least 2 entries expected")
    if not SPINDLE_RAW_MIN <= table.origin_raw <= table.end_raw <= SPINDLE_RAW_MAX:
        raise InputError(f"{source}: breakpoints outside the spindle signal range +-30000 raw")
    lo, hi = CLAMP_FORCE.valid_min, CLAMP_FORCE.valid_max
    if not all(lo <= v <= hi for v in table.values):
        raise InputError(f"{source}: an entry is outside the force range {lo}..{hi} N")
    if any(b < a for a, b in zip(table.values, table.values[1:])):
        raise InputError(f"{source}: entries must not decrease (a stiffness curve is monotone)")


# ---------------------------------------------------------------------- file
def table_to_json(table: StiffnessTable, figures: dict[str, object], params_source: str) -> str:
    doc = {
        "format": TABLE_FORMAT,
        "version": TABLE_VERSION,
        "generated_by": "python -m plant.calibration",
        "params_source": params_source,
        "params_sha256": table.params_sha256,
        "origin_raw": table.origin_raw,
        "spacing_log2": table.spacing_log2,
        "units": {"input": "MotorState_SpindlePos raw, 0.1 um", "values": "clamp force raw, 1 N"},
        "build": figures,
        "crc32": f"0x{table.crc32:08X}",
        "values": list(table.values),
    }
    return json.dumps(doc, indent=1) + "\n"


def write_table(table: StiffnessTable, figures: dict[str, object], params_source: str,
                path: str | Path = DEFAULT_TABLE_PATH) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(table_to_json(table, figures, params_source), encoding="utf-8")
    return path


# ---------------------------------------------------------------------- load (start-up)
def load_table(path: str | Path | None = None) -> StiffnessTable:
    """Read a JSON table, check its structure and CRC."""
    path = Path(path) if path is not None else DEFAULT_TABLE_PATH
    doc = read_table_doc(path, "stiffness table", TABLE_FORMAT, TABLE_VERSION,
                         ("origin_raw", "spacing_log2"))
    values = doc["values"]
    if not isinstance(doc.get("params_sha256"), str):
        raise InputError(f"{path}: params_sha256 must be a string")
    table = StiffnessTable(doc["origin_raw"], doc["spacing_log2"], tuple(values), doc["params_sha256"])
    check_crc32(path, doc, table.crc32)
    check_table(table, str(path))
    return table


@functools.lru_cache(maxsize=4)
def default_table() -> StiffnessTable:
    """The packaged table, loaded and checked once per process."""
    return load_table(DEFAULT_TABLE_PATH)
