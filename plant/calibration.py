"""The ECU's stiffness calibration, built from the plant: spindle position -> clamp force.

The end-of-line calibration of a brake, as an offline build step (float allowed): it
evaluates the plant's own pad law (:func:`plant.model.pad_force_n` at zero spindle
speed, i.e. eq 13 quasi-static) for a parameter file at uniform breakpoints and
saturates each entry to the force signal's valid range (0..50 000 N, the sensor's
measuring range). It picks the coarsest breakpoint spacing ``2**spacing_log2`` raw
(``spacing_log2`` from ``MAX_SPACING_LOG2`` down to 1) at which the ECU's integer
interpolation stays within ``INTERP_BUDGET_N`` of the exact law at every integer
position of the table (for the default set: 16 raw = 1.6 um, 40 N). The table format,
its lookup and its checks are the ECU's (:mod:`firmware_model.stiffness_table`).

``python -m plant.calibration [PARAMS.toml [OUT.json]]`` rewrites the packaged table
``firmware_model/tables/stiffness_table.json`` (or OUT.json) from the packaged
parameter file (or PARAMS.toml); a test rebuilds it and compares entry by entry.
"""

from __future__ import annotations

import hashlib
import sys
from pathlib import Path

from firmware_model.errors import InputError
from firmware_model.scaling import CLAMP_FORCE
from firmware_model.stiffness_table import (
    DEFAULT_TABLE_PATH,
    INTERP_BUDGET_N,
    MAX_SPACING_LOG2,
    SPINDLE_LSB_M,
    SPINDLE_RAW_MAX,
    StiffnessTable,
    check_table,
    default_table,
    write_table,
)
from plant.model import pack_params, pad_force_n
from plant.params import DEFAULT_PARAMS_PATH, PlantParams, load_params


def build_table(params_path: str | Path | None = None) -> tuple[StiffnessTable, dict[str, object]]:
    """Table from a plant parameter file (default plant/data/emb_default.toml), plus
    build figures (largest interpolation error, entries)."""
    path = Path(params_path) if params_path is not None else DEFAULT_PARAMS_PATH
    return build_table_for(load_params(path), hashlib.sha256(path.read_bytes()).hexdigest(), str(path))


def table_for_plant(params: PlantParams) -> StiffnessTable:
    """The end-of-line calibration of a brake given as parameters (no file: e.g. a plant
    variant of hil.sim.plants); its source hash is that of the parameters' repr."""
    sha = hashlib.sha256(repr(params).encode()).hexdigest()
    return build_table_for(params, sha, "parameters")[0]


def build_table_for(params: PlantParams, sha: str, source: str
                    ) -> tuple[StiffnessTable, dict[str, object]]:
    """:func:`build_table` on ``params`` (``sha``, ``source``: what they came from)."""
    packed = pack_params(params)

    def exact_n(z_raw: int) -> float:
        return min(float(pad_force_n(z_raw * SPINDLE_LSB_M, 0.0, packed)), float(CLAMP_FORCE.valid_max))

    worst = float("inf")
    for spacing_log2 in range(MAX_SPACING_LOG2, 0, -1):
        table = _sample(params.pad_gap_m, spacing_log2, exact_n, sha, source)
        step = 1 << spacing_log2
        worst = max(abs(table.force_raw(zr) - exact_n(zr))
                    for zr in range(table.origin_raw - step, table.end_raw + step))
        if worst <= INTERP_BUDGET_N:
            return table, {"max_interp_error_n": round(worst, 3), "entries": len(table.values)}
    raise InputError(f"{source}: interpolation error {worst:.1f} N exceeds {INTERP_BUDGET_N} N "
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
    check_table(table, source)
    return table


def table_for_params(params_path: str | Path | None) -> StiffnessTable:
    """The ECU's stiffness calibration for the brake a run simulates: the packaged table
    for the default parameters, else a table built from ``params_path`` (the
    end-of-line calibration of that brake; an ECU calibrated for another brake would
    see a healthy sensor as implausible). Raises InputError for a bad file."""
    if params_path is None:
        return default_table()
    return build_table(params_path)[0]


def main(argv: list[str] | None = None) -> int:
    """``python -m plant.calibration [PARAMS.toml [OUT.json]]``: build and write the table."""
    args = sys.argv[1:] if argv is None else argv
    if args[:1] == ["build"]:
        args = args[1:]
    if len(args) > 2 or any(a.startswith("-") for a in args):
        print("usage: python -m plant.calibration [PARAMS.toml [OUT.json]]", file=sys.stderr)
        return 2
    params = args[0] if args else None
    out = args[1] if len(args) > 1 else DEFAULT_TABLE_PATH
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
