"""The fuzzy controller's design file: universes, triangular sets, rules, inference.

A design is a TOML file (default: ``firmware_model/fuzzy_design.toml``, which explains
the chosen numbers). :func:`load_design` parses and validates it; every problem is one
line :class:`~firmware_model.errors.InputError` naming the file and the entry:

* not TOML, a missing or unknown key, a value of the wrong type or not finite;
* a universe whose bounds are not increasing;
* not exactly the seven sets NB, NM, NS, ZE, PS, PM, PB; a triangle ``[a, b, c]``
  whose points are unsorted (``a <= b <= c`` and ``a < c`` are required) or whose
  peaks are not strictly increasing from NB to PB;
* a point of the input universe where no set has a positive membership (a gap in the
  coverage: then "no rule fired" would be possible);
* an output set with no area inside the output universe;
* a rule table that names an unknown set or does not map every input set (a
  missing ``[rules]`` table means the identity NB -> NB ... PB -> PB, Table III);
* an inference other than Mamdani min implication / max aggregation / centroid.

Physical units: the input is the clamp-force error in N (request - measured), the
output the motor voltage in V. The integer ECU works on the raw signals defined in
:mod:`firmware_model.scaling`; the ``[table]`` section parameterises the lookup table
that :mod:`firmware_model.fuzzy_tables` builds from this design.
"""

from __future__ import annotations

import hashlib
import json
import math
import tomllib
from dataclasses import asdict, dataclass
from pathlib import Path

from firmware_model.errors import InputError

SET_NAMES: tuple[str, ...] = ("NB", "NM", "NS", "ZE", "PS", "PM", "PB")
DEFAULT_DESIGN_PATH = Path(__file__).with_name("fuzzy_design.toml")
_MIRROR = dict(zip(SET_NAMES, reversed(SET_NAMES)))


@dataclass(frozen=True)
class Triangle:
    """A triangular membership function with feet ``a``, ``c`` and peak ``b``.

    ``a == b`` (or ``b == c``) gives a shoulder: membership 1 at ``b`` and a vertical
    edge there. Units are those of the variable.
    """

    a: float
    b: float
    c: float

    def membership(self, x: float) -> float:
        """Degree of membership of ``x`` in [0, 1]."""
        if x == self.b:
            return 1.0
        if x <= self.a or x >= self.c:
            return 0.0
        if x < self.b:
            return (x - self.a) / (self.b - self.a)
        return (self.c - x) / (self.c - self.b)

    def mirrored(self) -> Triangle:
        """The triangle reflected about 0."""
        return Triangle(-self.c, -self.b, -self.a)


@dataclass(frozen=True)
class FuzzyVariable:
    """A linguistic variable: its universe ``[lo, hi]`` and its seven sets NB..PB."""

    name: str
    unit: str
    lo: float
    hi: float
    sets: tuple[Triangle, ...]  # in SET_NAMES order

    def set(self, name: str) -> Triangle:
        return self.sets[SET_NAMES.index(name)]

    def is_odd_symmetric(self) -> bool:
        """True when the universe and the sets are mirror images about 0."""
        return self.lo == -self.hi and all(
            self.set(name) == self.set(_MIRROR[name]).mirrored() for name in SET_NAMES
        )


@dataclass(frozen=True)
class TableOptions:
    """Parameters of the integer lookup table built from the design.

    ``frac_bits``: fractional bits of a table entry below the voltage signal's LSB
    (entries are voltage raw * 2**frac_bits). ``interp_budget_lsb``: the largest
    allowed interpolation error, in voltage LSB, when the build picks the breakpoint
    spacing. ``max_spacing_log2``: the coarsest spacing the build may try (2**n N).
    """

    frac_bits: int = 8
    interp_budget_lsb: float = 0.25
    max_spacing_log2: int = 10


@dataclass(frozen=True)
class FuzzyDesign:
    """A validated single-input Mamdani design (min / max / centroid)."""

    input: FuzzyVariable
    output: FuzzyVariable
    rules: tuple[str, ...]  # rules[i] = output set of input set SET_NAMES[i]
    table: TableOptions
    source: str

    @property
    def implication(self) -> str:
        return "min"

    @property
    def aggregation(self) -> str:
        return "max"

    @property
    def defuzzification(self) -> str:
        return "centroid"

    def is_odd_symmetric(self) -> bool:
        """True when the whole map is odd: mirrored sets and mirrored rules."""
        return (
            self.input.is_odd_symmetric()
            and self.output.is_odd_symmetric()
            and all(
                self.rules[SET_NAMES.index(_MIRROR[name])] == _MIRROR[out]
                for name, out in zip(SET_NAMES, self.rules)
            )
        )

    def canonical(self) -> dict[str, object]:
        """The design's content (not its file layout) as a JSON-ready dict."""
        content = asdict(self)
        content.pop("source")
        return content

    def sha256(self) -> str:
        """Hash of :meth:`canonical`: identical for files that differ only in layout."""
        text = json.dumps(self.canonical(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()


_INFERENCE = {"implication": "min", "aggregation": "max", "defuzzification": "centroid"}


def load_design(path: str | Path | None = None) -> FuzzyDesign:
    """Read and validate a design file (``None``: the packaged default design)."""
    path = Path(path) if path is not None else DEFAULT_DESIGN_PATH
    try:
        text = path.read_text(encoding="utf-8")
    except (FileNotFoundError, IsADirectoryError, PermissionError, UnicodeDecodeError) as err:
        raise InputError(f"{path}: cannot read design file ({err.__class__.__name__})") from None
    return parse_design(text, str(path))


def parse_design(text: str, source: str = "<design>") -> FuzzyDesign:
    """Validate the TOML ``text`` of a design; ``source`` names it in errors."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise InputError(f"{source}: not valid TOML ({err})") from None
    _only_keys(data, {"inference", "input", "output", "rules", "table"}, source, "")
    inference = _table(data, "inference", source, "")
    _only_keys(inference, set(_INFERENCE), source, "inference")
    for key, expected in _INFERENCE.items():
        value = inference.get(key, expected)
        if value != expected:
            raise InputError(
                f"{source}: inference.{key} = {value!r} is not supported (only {expected!r})"
            )
    variables = {
        name: _variable(_table(data, name, source, ""), name, source)
        for name in ("input", "output")
    }
    _check_input_coverage(variables["input"], source)
    _check_output_area(variables["output"], source)
    rules = _rules(_table(data, "rules", source, ""), source) if "rules" in data else SET_NAMES
    table = _table_options(data.get("table", {}), source)
    return FuzzyDesign(variables["input"], variables["output"], rules, table, source)


def _only_keys(table: dict, allowed: set[str], source: str, where: str) -> None:
    unknown = sorted(set(table) - allowed)
    if unknown:
        prefix = f"{where}." if where else ""
        raise InputError(f"{source}: unknown key {prefix}{unknown[0]}")


def _table(data: dict, key: str, source: str, where: str) -> dict:
    value = data.get(key)
    name = f"{where}.{key}" if where else key
    if value is None:
        raise InputError(f"{source}: missing [{name}]")
    if not isinstance(value, dict):
        raise InputError(f"{source}: {name} must be a table")
    return value


def _number(value: object, source: str, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"{source}: {name} must be a number, got {value!r}")
    if not math.isfinite(value):
        raise InputError(f"{source}: {name} must be finite, got {value!r}")
    return float(value)


def _variable(data: dict, which: str, source: str) -> FuzzyVariable:
    _only_keys(data, {"name", "unit", "universe", "sets"}, source, which)
    name = data.get("name", which)
    unit = data.get("unit", "")
    if not isinstance(name, str) or not isinstance(unit, str):
        raise InputError(f"{source}: {which}.name and {which}.unit must be strings")
    universe = data.get("universe")
    if not isinstance(universe, list) or len(universe) != 2:
        raise InputError(f"{source}: {which}.universe must be [lo, hi]")
    lo, hi = (_number(v, source, f"{which}.universe") for v in universe)
    if not lo < hi:
        raise InputError(f"{source}: {which}.universe [{lo}, {hi}] is unsorted (need lo < hi)")
    sets_data = _table(data, "sets", source, which)
    unknown = sorted(set(sets_data) - set(SET_NAMES))
    if unknown:
        raise InputError(
            f"{source}: {which}.sets: unknown set name {unknown[0]!r} "
            f"(expected {', '.join(SET_NAMES)})"
        )
    missing = [n for n in SET_NAMES if n not in sets_data]
    if missing:
        raise InputError(f"{source}: {which}.sets: missing set {missing[0]}")
    sets = []
    for set_name in SET_NAMES:
        points = sets_data[set_name]
        where = f"{which}.sets.{set_name}"
        if not isinstance(points, list) or len(points) != 3:
            raise InputError(f"{source}: {where} must be [a, b, c]")
        a, b, c = (_number(v, source, where) for v in points)
        if not (a <= b <= c and a < c):
            raise InputError(
                f"{source}: {where} = [{a:g}, {b:g}, {c:g}] is unsorted "
                "(need a <= b <= c and a < c)"
            )
        sets.append(Triangle(a, b, c))
    for prev_name, prev, cur_name, cur in zip(SET_NAMES, sets, SET_NAMES[1:], sets[1:]):
        if not prev.b < cur.b:
            raise InputError(
                f"{source}: {which}.sets: peaks unsorted, {prev_name} peak {prev.b:g} "
                f"is not below {cur_name} peak {cur.b:g}"
            )
    return FuzzyVariable(name, unit, lo, hi, tuple(sets))


def _check_input_coverage(var: FuzzyVariable, source: str) -> None:
    """Every point of the input universe must have a positive membership somewhere.

    Uncovered points form intervals bounded by set feet, so checking every foot, the
    universe bounds and the midpoints between consecutive distinct ones is complete.
    """
    edges = {var.lo, var.hi}
    for tri in var.sets:
        edges.update(p for p in (tri.a, tri.c) if var.lo <= p <= var.hi)
    points = sorted(edges)
    probes = points + [(p + q) / 2 for p, q in zip(points, points[1:])]
    for x in sorted(probes):
        if max(tri.membership(x) for tri in var.sets) <= 0.0:
            raise InputError(
                f"{source}: input.sets leave a gap in the coverage at {x:g} {var.unit} "
                "(no set has a positive membership there)"
            )


def _check_output_area(var: FuzzyVariable, source: str) -> None:
    for set_name, tri in zip(SET_NAMES, var.sets):
        if min(tri.c, var.hi) <= max(tri.a, var.lo):
            raise InputError(
                f"{source}: output.sets.{set_name} has no area inside the output universe"
            )


def _rules(data: dict, source: str) -> tuple[str, ...]:
    unknown = sorted(set(data) - set(SET_NAMES))
    if unknown:
        raise InputError(f"{source}: rules: unknown input set name {unknown[0]!r}")
    missing = [n for n in SET_NAMES if n not in data]
    if missing:
        raise InputError(f"{source}: rules: incomplete rule table, no rule for input {missing[0]}")
    for name in SET_NAMES:
        if data[name] not in SET_NAMES:
            raise InputError(f"{source}: rules.{name} = {data[name]!r} is not a set name")
    return tuple(data[name] for name in SET_NAMES)


def _table_options(data: object, source: str) -> TableOptions:
    if not isinstance(data, dict):
        raise InputError(f"{source}: table must be a table")
    defaults = TableOptions()
    _only_keys(data, set(asdict(defaults)), source, "table")
    frac_bits = data.get("frac_bits", defaults.frac_bits)
    spacing = data.get("max_spacing_log2", defaults.max_spacing_log2)
    for key, value, hi in (("frac_bits", frac_bits, 12), ("max_spacing_log2", spacing, 12)):
        if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= hi:
            raise InputError(f"{source}: table.{key} must be an integer in 0..{hi}")
    budget = _number(data.get("interp_budget_lsb", defaults.interp_budget_lsb), source,
                     "table.interp_budget_lsb")
    if not 0.0 < budget <= 0.5:
        raise InputError(f"{source}: table.interp_budget_lsb must be in (0, 0.5]")
    return TableOptions(frac_bits, budget, spacing)
