"""Parameters of the EMB brake corner: one frozen dataclass, loaded from TOML.

The default set is ``plant/data/emb_default.toml``; every value there carries its unit
(in the key name) and its source or reason (in the comment). All values are SI.

``load_params(path)`` validates the file and raises
:class:`firmware_model.errors.InputError` with one line naming the file and the key:

* malformed TOML, a missing section/key, an unknown section/key;
* a value that is not a finite real number (bools, strings, nan, inf);
* a non-positive mass, inertia, stiffness, resistance, inductance, motor constant,
  radius, lead, stick band or relaxation time (``> 0`` required);
* a negative damping, friction coefficient, backlash or gap (``>= 0`` required);
* the physics of a set is checked above this module (it needs the model and the
  integrator, which import this one): :func:`plant.physics.load_checked_params` is
  this loader plus :func:`plant.physics.check_physics`, a set whose fastest linearised
  mode needs more than ``plant.integrator.MAX_STEPS_PER_PERIOD`` RK4 steps per 1 ms
  control period (e.g. ``caliper_mass_kg = 1e-6``). The step count is the only
  allocation size a set controls (the open loop stores every step), so that bound
  also bounds memory.

``PlantParams.as_array()`` packs the values in field order into the float64 vector the
compiled model reads (index constants ``plant.params.IDX_<FIELD>``).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

from firmware_model.errors import InputError


DEFAULT_PARAMS_PATH = Path(__file__).resolve().parent / "data" / "emb_default.toml"

_POS = "positive"
_NONNEG = "nonnegative"


def _p(section: str, rule: str) -> dict:
    return {"section": section, "rule": rule}


@dataclass(frozen=True)
class PlantParams:
    """The full model's parameters (paper symbol in each comment; SI units)."""

    # [motor]
    resistance_ohm: float = field(metadata=_p("motor", _POS))  # R
    inductance_h: float = field(metadata=_p("motor", _POS))  # L
    torque_constant_nm_per_a: float = field(metadata=_p("motor", _POS))  # K_t
    back_emf_v_s_per_rad: float = field(metadata=_p("motor", _POS))  # K_e
    # [geometry]
    sun_radius_m: float = field(metadata=_p("geometry", _POS))  # r_s
    planet_radius_m: float = field(metadata=_p("geometry", _POS))  # r_p
    carrier_radius_m: float = field(metadata=_p("geometry", _POS))  # r_n
    screw_lead_m: float = field(metadata=_p("geometry", _POS))  # p (per revolution)
    # [inertia]
    sun_inertia_kg_m2: float = field(metadata=_p("inertia", _POS))  # J_s
    planet_inertia_kg_m2: float = field(metadata=_p("inertia", _POS))  # J_p (lumped)
    planet_mass_kg: float = field(metadata=_p("inertia", _POS))  # m_p (lumped)
    nut_inertia_kg_m2: float = field(metadata=_p("inertia", _POS))  # J_n
    spindle_mass_kg: float = field(metadata=_p("inertia", _POS))  # m_sp
    caliper_mass_kg: float = field(metadata=_p("inertia", _POS))  # m_b
    # [stiffness]
    sun_planet_mesh_n_per_m: float = field(metadata=_p("stiffness", _POS))  # k_sp
    planet_ring_mesh_n_per_m: float = field(metadata=_p("stiffness", _POS))  # k_pr
    planet_pin_n_per_m: float = field(metadata=_p("stiffness", _POS))  # k_pn
    nut_spindle_n_per_m: float = field(metadata=_p("stiffness", _POS))  # K_ns
    pad_n_per_m: float = field(metadata=_p("stiffness", _POS))  # K_sp1
    caliper_n_per_m: float = field(metadata=_p("stiffness", _POS))  # K_c
    # [damping]
    sun_planet_mesh_n_s_per_m: float = field(metadata=_p("damping", _NONNEG))  # c_sp
    planet_ring_mesh_n_s_per_m: float = field(metadata=_p("damping", _NONNEG))  # c_pr
    planet_pin_n_s_per_m: float = field(metadata=_p("damping", _NONNEG))  # c_pn
    nut_spindle_n_s_per_m: float = field(metadata=_p("damping", _NONNEG))  # C_ns
    pad_n_s_per_m: float = field(metadata=_p("damping", _NONNEG))  # C_sp1
    caliper_n_s_per_m: float = field(metadata=_p("damping", _NONNEG))  # C_c
    spindle_caliper_n_s_per_m: float = field(metadata=_p("damping", _NONNEG))  # C_sb
    sun_viscous_nm_s_per_rad: float = field(metadata=_p("damping", _NONNEG))  # C_s
    sun_nut_viscous_nm_s_per_rad: float = field(metadata=_p("damping", _NONNEG))  # C_sn
    planet_viscous_nm_s_per_rad: float = field(metadata=_p("damping", _NONNEG))  # C_p
    nut_viscous_nm_s_per_rad: float = field(metadata=_p("damping", _NONNEG))  # C_n
    # [friction]
    sun_static_nm: float = field(metadata=_p("friction", _NONNEG))  # M_s0
    sun_load_coefficient: float = field(metadata=_p("friction", _NONNEG))  # M_sg1
    planet_static_nm: float = field(metadata=_p("friction", _NONNEG))  # M_p0
    planet_load_coefficient: float = field(metadata=_p("friction", _NONNEG))  # M_pg1
    nut_static_nm: float = field(metadata=_p("friction", _NONNEG))  # M_n0
    nut_load_m: float = field(metadata=_p("friction", _NONNEG))  # M_n1
    caliper_pin_n: float = field(metadata=_p("friction", _NONNEG))  # F_bt
    # [clearance]
    sun_planet_backlash_m: float = field(metadata=_p("clearance", _NONNEG))  # B_sp
    planet_ring_backlash_m: float = field(metadata=_p("clearance", _NONNEG))  # B_pr
    planet_pin_backlash_m: float = field(metadata=_p("clearance", _NONNEG))  # B_pn
    nut_spindle_backlash_m: float = field(metadata=_p("clearance", _NONNEG))  # B_ns
    pad_gap_m: float = field(metadata=_p("clearance", _NONNEG))  # BG
    # [stick]
    sun_band_rad_s: float = field(metadata=_p("stick", _POS))
    planet_band_rad_s: float = field(metadata=_p("stick", _POS))
    nut_band_rad_s: float = field(metadata=_p("stick", _POS))
    caliper_band_m_s: float = field(metadata=_p("stick", _POS))
    stick_relaxation_s: float = field(metadata=_p("stick", _POS))

    @property
    def gear_ratio(self) -> float:
        """Motor-to-carrier reduction N = 1 + r_r / r_s with r_r = r_n + r_p (-)."""
        return 1.0 + (self.carrier_radius_m + self.planet_radius_m) / self.sun_radius_m

    @property
    def lead_m_per_rad(self) -> float:
        """Roller-screw lead per nut radian p / 2pi (m/rad)."""
        return self.screw_lead_m / (2.0 * math.pi)

    def as_array(self) -> np.ndarray:
        """Values in field order as a float64 vector (read by the compiled model)."""
        return np.array([getattr(self, f.name) for f in fields(self)], dtype=np.float64)

    def replace(self, **changes: float) -> "PlantParams":
        """A copy with some values changed, validated like a file."""
        values = {f.name: getattr(self, f.name) for f in fields(self)}
        for key, value in changes.items():
            if key not in values:
                raise InputError(f"PlantParams.replace: unknown parameter {key!r}")
            values[key] = value
        for f in fields(self):
            _check_value("PlantParams.replace", f.metadata["section"], f.name,
                         values[f.name], f.metadata["rule"])
        return PlantParams(**{k: float(v) for k, v in values.items()})


FIELD_NAMES: tuple[str, ...] = tuple(f.name for f in fields(PlantParams))
# Index constants for the compiled model: IDX_RESISTANCE_OHM, ...
for _i, _name in enumerate(FIELD_NAMES):
    globals()[f"IDX_{_name.upper()}"] = _i
N_PARAMS = len(FIELD_NAMES)


def _check_value(source: str, section: str, key: str, value: object, rule: str) -> None:
    where = f"{source}: [{section}] {key}"
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"{where}: must be a number, got {value!r}")
    if not math.isfinite(value):
        raise InputError(f"{where}: must be finite, got {value!r}")
    if rule == _POS and not value > 0:
        raise InputError(f"{where}: must be > 0, got {value!r}")
    if rule == _NONNEG and not value >= 0:
        raise InputError(f"{where}: must be >= 0, got {value!r}")


def parse_params(data: dict, source: str) -> PlantParams:
    """Validate a parsed TOML document (``{section: {key: value}}``); ``source`` names it.

    Types and signs (the physics of a set: :func:`plant.physics.check_physics`)."""
    return _parse_fields(data, source)


def _parse_fields(data: dict, source: str) -> PlantParams:
    """The type and sign checks of ``parse_params``, without the physics check."""
    expected: dict[str, dict[str, str]] = {}
    for f in fields(PlantParams):
        expected.setdefault(f.metadata["section"], {})[f.name] = f.metadata["rule"]
    for section in data:
        if section not in expected:
            raise InputError(f"{source}: unknown section [{section}]")
        if not isinstance(data[section], dict):
            raise InputError(f"{source}: [{section}] must be a table, got {data[section]!r}")
        for key in data[section]:
            if key not in expected[section]:
                raise InputError(f"{source}: [{section}] {key}: unknown key")
    values: dict[str, float] = {}
    for section, keys in expected.items():
        if section not in data:
            raise InputError(f"{source}: missing section [{section}]")
        for key, rule in keys.items():
            if key not in data[section]:
                raise InputError(f"{source}: [{section}] {key}: missing key")
            value = data[section][key]
            _check_value(source, section, key, value, rule)
            values[key] = float(value)
    return PlantParams(**values)


def load_params(path: str | Path | None = None) -> PlantParams:
    """Load and validate a parameter file (the default set when ``path`` is None)."""
    file = Path(path) if path is not None else DEFAULT_PARAMS_PATH
    try:
        text = file.read_bytes().decode("utf-8")
    except (FileNotFoundError, IsADirectoryError, PermissionError) as err:
        raise InputError(f"{file}: cannot read parameter file ({err.strerror})") from None
    except UnicodeDecodeError as err:
        raise InputError(f"{file}: not UTF-8 text ({err.reason})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise InputError(f"{file}: malformed TOML: {err}") from None
    return parse_params(data, str(file))
