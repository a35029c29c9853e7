"""The brake's stiffness curve as an integer calibration table: spindle position -> force.

Used by the ECU's model-based plausibility check of the clamp-force sensor
(:class:`firmware_model.ecu.EcuTask`): the spindle position of CORNER_MotorState
(``MotorState_SpindlePos``, raw int16, 0.1 um LSB, +-3 mm) implies a clamp force
through the pad/caliper stiffness; a measured force far from it is implausible.

Build (offline, float allowed): :func:`build_table` evaluates the plant's own pad law
(:func:`plant.model.pad_force_n` at zero spindle speed, i.e. eq 13 quasi-static) for the
parameter file ``plant/data/emb_default.toml`` at uniform breakpoints, and saturates
each entry to the force signal's valid range (0..50 000 N, the sensor's measuring
range). The build picks the coarsest breakpoint spacing ``2**spacing_log2`` raw
(``spacing_log2`` from ``MAX_SPACING_LOG2`` down to 1) at which the integer
interpolation (below) stays within ``INTERP_BUDGET_N`` of the exact law at every
integer position of the table (for the default set: 16 raw = 1.6 um, 40 N).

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
Regenerate with ``python -m firmware_model.stiffness_table build``.
"""

from __future__ import annotations

import functools
import hashlib
import json
import struct
import sys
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


def _check(table: StiffnessTable, source: str) -> None:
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


# ---------------------------------------------------------------------- build (offline)
def build_table(params_path: str | Path | None = None) -> tuple[StiffnessTable, dict[str, object]]:
    """Table from a plant parameter file (default plant/data/emb_default.toml), plus
    build figures (largest interpolation error, entries)."""
    from plant.model import pack_params, pad_force_n  # offline tooling: the plant's own law
    from plant.params import DEFAULT_PARAMS_PATH, load_params

    path = Path(params_path) if params_path is not None else DEFAULT_PARAMS_PATH
    params = load_params(path)
    packed = pack_params(params)
    sha = hashlib.sha256(path.read_bytes()).hexdigest()

    def exact_n(z_raw: int) -> float:
        return min(float(pad_force_n(z_raw * SPINDLE_LSB_M, 0.0, packed)), float(CLAMP_FORCE.valid_max))

    worst = float("inf")
    for spacing_log2 in range(MAX_SPACING_LOG2, 0, -1):
        table = _sample(params.pad_gap_m, spacing_log2, exact_n, sha, str(path))
        step = 1 << spacing_log2
        worst = max(abs(table.force_raw(zr) - exact_n(zr))
                    for zr in range(table.origin_raw - step, table.end_raw + step))
        if worst <= INTERP_BUDGET_N:
            return table, {"max_interp_error_n": round(worst, 3), "entries": len(table.values)}
    raise InputError(f"{path}: interpolation error {worst:.1f} N exceeds {INTERP_BUDGET_N} N "
                     "even at the finest spacing")


def _sample(gap_m: float, spacing_log2: int, exact_n, sha: str, source: str) -> StiffnessTable:  # noqa: ANN001
    step = 1 << spacing_log2
    gap_raw = int(gap_m / SPINDLE_LSB_M)  # floor: entry 0 still in the gap
    origin = (gap_raw >> spacing_log2) << spacing_log2
    values = []
    z = origin
    while True:
        if z > SPINDLE_RAW_MAX:
            raise InputError(f"{source}: the pad does not reach {CLAMP_FORCE.valid_max} N within +3 mm")
        force = exact_n(z)
        values.append(min(CLAMP_FORCE.valid_max, int(force + 0.5)))
        if values[-1] >= CLAMP_FORCE.valid_max:
            break
        z += step
    table = StiffnessTable(origin, spacing_log2, tuple(values), sha)
    _check(table, source)
    return table


def table_to_json(table: StiffnessTable, figures: dict[str, object], params_source: str) -> str:
    doc = {
        "format": TABLE_FORMAT,
        "version": TABLE_VERSION,
        "generated_by": "python -m firmware_model.stiffness_table build",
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
    _check(table, str(path))
    return table


@functools.lru_cache(maxsize=4)
def default_table() -> StiffnessTable:
    """The packaged table, loaded and checked once per process."""
    return load_table(DEFAULT_TABLE_PATH)


def table_for_params(params_path: str | Path | None) -> StiffnessTable:
    """The ECU's stiffness calibration for the brake a run simulates: the packaged table
    for the default parameters, else a table built from ``params_path`` (the
    end-of-line calibration of that brake; an ECU calibrated for another brake would
    see a healthy sensor as implausible). Raises InputError for a bad file."""
    if params_path is None:
        return default_table()
    return build_table(params_path)[0]


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if args[:1] != ["build"] or len(args) > 3:
        print("usage: python -m firmware_model.stiffness_table build [PARAMS.toml [OUT.json]]", file=sys.stderr)
        return 2
    params = args[1] if len(args) > 1 else None
    out = args[2] if len(args) > 2 else DEFAULT_TABLE_PATH
    try:
        table, figures = build_table(params)
    except InputError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    source = Path(params).name if params else "plant/data/emb_default.toml"
    path = write_table(table, figures, source, out)
    print(f"{path}: {len(table.values)} entries, CRC-32 0x{table.crc32:08X}, "
          f"max interpolation error {figures['max_interp_error_n']} N")
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
