"""The two-input fuzzy PI's design file: partitions, singletons, rule table, integrator.

A design is a TOML file (default: ``firmware_model/fuzzy_pi_design.toml``, which explains
the chosen numbers). :func:`load_pi_design` parses and validates it; every problem is a
one-line :class:`~firmware_model.errors.InputError` naming the file and the entry.

The inference is fixed by construction (product-sum-gravity): each input has seven
triangular sets NB..PB given by their peaks only. Set k is the triangle
``[p(k-1), p(k), p(k+1)]``; NB is 1 below its peak and PB above its peak (shoulders), so
the sets of an input form a partition of unity (neighbours cross at 0.5, memberships sum
to 1 everywhere). Each of the 7 x 7 rules has a singleton consequent (``[rules]`` names
one of the seven output singletons); rule firing = product of the two memberships; output
= weighted average of the singletons. With these choices the output surface is exactly
bilinear between neighbouring peaks (:mod:`firmware_model.fuzzy_pi_float`).

Inputs and their raw units (:mod:`firmware_model.scaling`): the clamp-force error in N
(raw 1 N: every peak must be a whole newton) and the integral of the error scaled by
Ki, in V (raw 0.01 V: every peak must be a whole 0.01 V). The ``[integrator]`` section holds
the integer constants of that integral and ``[table]`` those of the lookup table that
:mod:`firmware_model.fuzzy_pi_table` builds from the design.
"""

from __future__ import annotations

import hashlib
import json
import math
import tomllib
from dataclasses import asdict, dataclass
from pathlib import Path

from firmware_model.errors import InputError
from firmware_model.fuzzy_design import SET_NAMES
from firmware_model.scaling import FORCE_ERROR_LSB_N, VOLTAGE

DEFAULT_PI_DESIGN_PATH = Path(__file__).with_name("fuzzy_pi_design.toml")
CYCLE_S = 1e-3  # the ECU task period T


@dataclass(frozen=True)
class PartitionAxis:
    """One input: seven strictly increasing peaks (physical unit) and their raw values."""

    name: str
    unit: str
    raw_lsb: float  # physical value of one raw step
    peaks: tuple[float, ...]
    peaks_raw: tuple[int, ...]


@dataclass(frozen=True)
class IntegratorConstants:
    """The integral's integer law: integ_acc += error_raw * ki_num while |e| <= band_n;
    integ_acc LSB = 0.01 V / 2**acc_frac (the integral input's raw is integ_acc >> acc_frac)."""

    ki_num: int
    acc_frac: int
    band_n: int

    @property
    def ki_v_per_n_s(self) -> float:
        return self.ki_num / (1 << self.acc_frac) * VOLTAGE.lsb / CYCLE_S


@dataclass(frozen=True)
class TableOptions:
    """Lookup-table constants: entry fraction bits and the widest cell per axis (log2 raw)."""

    frac_bits: int
    error_max_cell_log2: int
    integral_max_cell_log2: int


@dataclass(frozen=True)
class FuzzyPiDesign:
    error: PartitionAxis
    integral: PartitionAxis
    singletons_v: tuple[float, ...]  # output singletons NB..PB, V
    rules: tuple[tuple[int, ...], ...]  # [error set][integral set] -> singleton index
    integrator: IntegratorConstants
    table: TableOptions
    source: str

    def consequents_v(self) -> tuple[tuple[float, ...], ...]:
        """The 7 x 7 rule consequents (V): singleton of rule (error set i, integral set j)."""
        return tuple(tuple(self.singletons_v[k] for k in row) for row in self.rules)

    def canonical(self) -> dict:
        doc = asdict(self)
        doc.pop("source")
        return doc

    def sha256(self) -> str:
        """Hash of :meth:`canonical`: identical for files that differ only in layout."""
        text = json.dumps(self.canonical(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()


def _number(src: str, key: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise InputError(f"{src}: {key} must be a finite number, got {value!r}")
    return float(value)


def _int(src: str, key: str, value: object, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise InputError(f"{src}: {key} must be an integer in {lo}..{hi}, got {value!r}")
    return value


def _table(src: str, doc: dict, key: str, keys: set[str]) -> dict:
    section = doc.get(key)
    if not isinstance(section, dict):
        raise InputError(f"{src}: missing table [{key}]")
    missing, unknown = keys - set(section), set(section) - keys
    if missing or unknown:
        raise InputError(f"{src}: [{key}] needs exactly {', '.join(sorted(keys))} "
                         f"(missing {sorted(missing)}, unknown {sorted(unknown)})")
    return section


def _axis(src: str, doc: dict, key: str, raw_lsb: float) -> PartitionAxis:
    sec = _table(src, doc, key, {"name", "unit", "peaks"})
    peaks = sec["peaks"]
    if not isinstance(peaks, list) or len(peaks) != len(SET_NAMES):
        raise InputError(f"{src}: [{key}] peaks must list 7 numbers (NB..PB)")
    values = tuple(_number(src, f"[{key}] peaks", p) for p in peaks)
    if any(b <= a for a, b in zip(values, values[1:])):
        raise InputError(f"{src}: [{key}] peaks must be strictly increasing")
    raws = []
    for p in values:
        raw = round(p / raw_lsb)
        if abs(raw * raw_lsb - p) > 1e-9 * max(1.0, abs(p)) or abs(raw) >= 1 << 20:
            raise InputError(f"{src}: [{key}] peak {p} is not a whole raw step ({raw_lsb}) "
                             "within +-2^20 raw")
        raws.append(raw)
    return PartitionAxis(str(sec["name"]), str(sec["unit"]), raw_lsb, values, tuple(raws))


def load_pi_design(path: str | Path | None = None) -> FuzzyPiDesign:
    """Parse and validate a fuzzy PI design (InputError naming the problem)."""
    path = Path(path) if path is not None else DEFAULT_PI_DESIGN_PATH
    src = str(path)
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as err:
        raise InputError(f"{src}: cannot read the fuzzy PI design ({err.__class__.__name__})") from None
    except tomllib.TOMLDecodeError as err:
        raise InputError(f"{src}: not valid TOML ({err})") from None
    known = {"inference", "error", "integral", "output", "rules", "integrator", "table"}
    if set(doc) != known:
        raise InputError(f"{src}: sections must be exactly {', '.join(sorted(known))}")
    inference = _table(src, doc, "inference", {"and", "defuzzification"})
    if (inference["and"], inference["defuzzification"]) != ("product", "weighted-average"):
        raise InputError(f"{src}: [inference] must be and = \"product\", "
                         "defuzzification = \"weighted-average\" (product-sum-gravity)")
    error = _axis(src, doc, "error", FORCE_ERROR_LSB_N)
    integral = _axis(src, doc, "integral", VOLTAGE.lsb)
    out = _table(src, doc, "output", {"name", "unit", "singletons"})
    singletons = out["singletons"]
    if not isinstance(singletons, list) or len(singletons) != len(SET_NAMES):
        raise InputError(f"{src}: [output] singletons must list 7 numbers (NB..PB)")
    singletons_v = tuple(_number(src, "[output] singletons", s) for s in singletons)
    limit_v = VOLTAGE.valid_max * VOLTAGE.lsb
    if any(abs(s) > limit_v for s in singletons_v):
        raise InputError(f"{src}: [output] singletons must lie within +-{limit_v} V")
    rules_doc = _table(src, doc, "rules", set(SET_NAMES))
    rules = []
    for name in SET_NAMES:
        row = rules_doc[name]
        if not isinstance(row, list) or len(row) != 7 or any(r not in SET_NAMES for r in row):
            raise InputError(f"{src}: [rules] {name} must list 7 of {', '.join(SET_NAMES)}")
        rules.append(tuple(SET_NAMES.index(r) for r in row))
    integ = _table(src, doc, "integrator", {"ki_num", "acc_frac", "band_n"})
    integrator = IntegratorConstants(_int(src, "[integrator] ki_num", integ["ki_num"], 0, 1 << 15),
                                     _int(src, "[integrator] acc_frac", integ["acc_frac"], 0, 16),
                                     _int(src, "[integrator] band_n", integ["band_n"], 0, 65_535))
    tab = _table(src, doc, "table", {"frac_bits", "error_max_cell_log2", "integral_max_cell_log2"})
    table = TableOptions(_int(src, "[table] frac_bits", tab["frac_bits"], 0, 8),
                         _int(src, "[table] error_max_cell_log2", tab["error_max_cell_log2"], 0, 12),
                         _int(src, "[table] integral_max_cell_log2", tab["integral_max_cell_log2"],
                              0, 12))
    return FuzzyPiDesign(error, integral, singletons_v, tuple(rules), integrator, table, src)
