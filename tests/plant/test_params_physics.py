"""Parameter sets that pass the type checks but not physics: refused at load, naming the key.

The check (plant.physics.check_physics) refuses a set whose fastest linearised mode needs
more than plant.integrator.MAX_STEPS_PER_PERIOD RK4 steps per 1 ms control period.
Every case writes a real TOML file (the default set with one or two values changed)
and loads it with load_checked_params (what every --params command uses); the CLI
cases run `emb-hil` as a subprocess.
"""

from __future__ import annotations

import dataclasses
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from firmware_model.errors import InputError
from plant.corner import BrakeCorner
from plant.integrator import (
    MAX_STEPS_PER_PERIOD,
    check_step,
    choose_step_s,
    max_stable_rate_per_s,
)
from plant.params import DEFAULT_PARAMS_PATH, PlantParams
from plant.physics import load_checked_params as load_params

DEFAULT_TEXT = DEFAULT_PARAMS_PATH.read_text(encoding="utf-8")
EMB_HIL = Path(sys.executable).with_name("emb-hil")


def _set(text: str, key: str, value: float) -> str:
    new, n = re.subn(rf"(?m)^{key}\s*=\s*\S+", f"{key} = {value!r}", text)
    assert n == 1, key
    return new


def _write(tmp_path: Path, **values: float) -> Path:
    text = DEFAULT_TEXT
    for key, value in values.items():
        text = _set(text, key, value)
    path = tmp_path / "params.toml"
    path.write_text(text, encoding="utf-8")
    return path


def _refused(path: Path) -> str:
    with pytest.raises(InputError) as info:
        load_params(path)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(f"{path}: ")
    return message


def test_the_default_set_passes_with_its_64_steps():
    params = load_params()
    check = check_step(params)
    assert check.ok and check.steps == 64 <= MAX_STEPS_PER_PERIOD
    assert choose_step_s(params) == 1e-3 / 64


@pytest.mark.parametrize("mass_kg", [1e-30, 1e-6])
def test_a_tiny_caliper_mass_is_refused_naming_it(tmp_path, mass_kg):
    message = _refused(_write(tmp_path, caliper_mass_kg=mass_kg))
    assert f"[inertia] caliper_mass_kg = {mass_kg!r}" in message
    assert "caliper_n_s_per_m" in message          # C_c / m_b is the fast (real) pole
    assert f"at most {MAX_STEPS_PER_PERIOD}" in message and "RK4 steps per 1 ms" in message


@pytest.mark.parametrize(("key", "value", "partner"), [
    ("caliper_n_per_m", 1e14, "caliper_mass_kg"),
    ("planet_inertia_kg_m2", 1e-9, "planet_radius_m"),
    ("spindle_mass_kg", 1e-4, None),
    ("inductance_h", 1e-9, "resistance_ohm"),
    ("stick_relaxation_s", 1e-9, None),
    ("nut_spindle_n_s_per_m", 1e6, "spindle_mass_kg"),
    ("sun_nut_viscous_nm_s_per_rad", 1e3, "nut_inertia_kg_m2"),
    ("sun_planet_mesh_n_per_m", 1e300, None),
])
def test_other_stiff_keys_are_refused_naming_the_key(tmp_path, key, value, partner):
    message = _refused(_write(tmp_path, **{key: value}))
    assert f"] {key} = {value!r}" in message.split(":")[1]
    if partner is not None:
        assert "(with [" in message and partner in message


def test_an_overflowing_value_is_refused_naming_it(tmp_path):
    message = _refused(_write(tmp_path, caliper_mass_kg=5e-324))
    assert "[inertia] caliper_mass_kg = 5e-324" in message and "overflows" in message
    message = _refused(_write(tmp_path, carrier_radius_m=1e200))
    assert "[geometry] carrier_radius_m = 1e+200" in message


def test_the_changed_key_is_blamed_not_its_unchanged_partner(tmp_path):
    """Two keys far from the default: the one that makes the mode fast is named."""
    message = _refused(_write(tmp_path, caliper_mass_kg=1e-6, pad_gap_m=1e-3))
    assert message.split(":")[1].strip().startswith("[inertia] caliper_mass_kg")


def _planet_inertia_at_the_bound() -> float:
    """The planet inertia (kg m^2) at which the default set needs exactly the bound:
    the fastest mode (planet spin) grows as J_p^-1/2, bisected on log J_p."""
    base = load_params()
    lo, hi = math.log(base.planet_inertia_kg_m2 / 100), math.log(base.planet_inertia_kg_m2)
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        if check_step(dataclasses.replace(base, planet_inertia_kg_m2=math.exp(mid))).ok:
            hi = mid
        else:
            lo = mid
    return math.exp(hi)


def test_a_set_near_the_bound_passes_or_fails_on_the_right_side(tmp_path):
    j_bound = _planet_inertia_at_the_bound()
    above = load_params(_write(tmp_path, planet_inertia_kg_m2=j_bound * 1.02))
    check = check_step(above)
    assert check.ok and MAX_STEPS_PER_PERIOD - 8 <= check.steps <= MAX_STEPS_PER_PERIOD
    assert check.rate_per_s <= max_stable_rate_per_s() < 1.05 * check.rate_per_s
    # it does integrate at its chosen step: 50 ms driving the gear train into contact
    corner = BrakeCorner(above)
    assert corner.dt_s == pytest.approx(1e-3 / check.steps)
    for _ in range(50):
        corner.advance(20.0, 1e-3)
    assert np.all(np.isfinite(corner.state))
    message = _refused(_write(tmp_path, planet_inertia_kg_m2=j_bound * 0.98))
    assert "[inertia] planet_inertia_kg_m2" in message


def test_the_corner_and_choose_step_refuse_a_set_built_without_the_loader():
    base = load_params()
    unchecked = base.replace(caliper_mass_kg=1e-6)  # types only: no file, no loader
    with pytest.raises(InputError, match=r"plant parameters: \[inertia\] caliper_mass_kg"):
        BrakeCorner(unchecked)
    unchecked = dataclasses.replace(base, caliper_mass_kg=1e-6)
    assert isinstance(unchecked, PlantParams)
    with pytest.raises(InputError, match="RK4 steps"):
        choose_step_s(unchecked)


def _emb_hil(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([str(EMB_HIL), *args], check=False, cwd=cwd, capture_output=True, text=True,
                          timeout=240)


@pytest.mark.parametrize("command", [["sim"], ["openloop"]])
@pytest.mark.parametrize("mass_kg", [1e-30, 1e-6])
def test_cli_refuses_with_one_line_and_exit_2(tmp_path, command, mass_kg):
    path = _write(tmp_path, caliper_mass_kg=mass_kg)
    proc = _emb_hil(*command, "--params", str(path), "--json", "out.json", cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith(f"emb-hil: error: {path}: [inertia] caliper_mass_kg")
    assert "Traceback" not in proc.stderr and proc.stdout == ""
    assert not (tmp_path / "out.json").exists()   # refused before any work
