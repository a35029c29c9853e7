"""Parameter loading: the default set loads; each class of bad file is one InputError line."""

from __future__ import annotations

import math
import re
from pathlib import Path

import pytest

from firmware_model.errors import InputError
from plant.params import DEFAULT_PARAMS_PATH, FIELD_NAMES, PlantParams, load_params

DEFAULT_TEXT = DEFAULT_PARAMS_PATH.read_text()


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "params.toml"
    path.write_text(text)
    return path


def _set(text: str, key: str, value: str) -> str:
    new, n = re.subn(rf"(?m)^{key}\s*=\s*\S+", f"{key} = {value}", text)
    assert n == 1, key
    return new


def _reject(tmp_path: Path, text: str, *needles: str) -> str:
    path = _write(tmp_path, text)
    with pytest.raises(InputError) as info:
        load_params(path)
    msg = str(info.value)
    assert "\n" not in msg
    assert str(path) in msg
    for needle in needles:
        assert needle in msg
    return msg


def test_default_set_loads_with_every_field():
    params = load_params()
    assert isinstance(params, PlantParams)
    assert all(math.isfinite(getattr(params, name)) for name in FIELD_NAMES)
    assert params.gear_ratio == pytest.approx(6.0)
    assert load_params(DEFAULT_PARAMS_PATH) == params


def test_every_default_value_documents_its_source():
    for line in DEFAULT_TEXT.splitlines():
        if re.match(r"^\w+\s*=", line):
            assert "#" in line and len(line.split("#", 1)[1].strip()) > 10, line


def test_missing_key(tmp_path):
    text = re.sub(r"(?m)^pad_gap_m\s*=.*$", "", DEFAULT_TEXT)
    _reject(tmp_path, text, "pad_gap_m", "missing")


def test_unknown_key(tmp_path):
    text = DEFAULT_TEXT.replace("[motor]\n", "[motor]\nresistence_ohm = 1.0\n")
    _reject(tmp_path, text, "resistence_ohm", "unknown")


def test_unknown_section(tmp_path):
    _reject(tmp_path, DEFAULT_TEXT + "\n[extra]\nx = 1.0\n", "[extra]", "unknown")


@pytest.mark.parametrize("value", ["nan", "inf", "-inf"])
def test_non_finite_value(tmp_path, value):
    _reject(tmp_path, _set(DEFAULT_TEXT, "inductance_h", value), "inductance_h", "finite")


def test_non_number_value(tmp_path):
    _reject(tmp_path, _set(DEFAULT_TEXT, "pad_n_per_m", '"stiff"'), "pad_n_per_m", "number")


@pytest.mark.parametrize("key", ["caliper_mass_kg", "spindle_mass_kg", "sun_inertia_kg_m2",
                                 "planet_inertia_kg_m2", "nut_spindle_n_per_m", "pad_n_per_m",
                                 "caliper_n_per_m"])
@pytest.mark.parametrize("value", ["0.0", "-1.0"])
def test_non_positive_mass_inertia_stiffness(tmp_path, key, value):
    _reject(tmp_path, _set(DEFAULT_TEXT, key, value), key, "> 0")


def test_negative_damping_rejected_zero_allowed(tmp_path):
    _reject(tmp_path, _set(DEFAULT_TEXT, "pad_n_s_per_m", "-1.0"), "pad_n_s_per_m", ">= 0")
    params = load_params(_write(tmp_path, _set(DEFAULT_TEXT, "pad_n_s_per_m", "0.0")))
    assert params.pad_n_s_per_m == 0.0


def test_malformed_toml(tmp_path):
    _reject(tmp_path, DEFAULT_TEXT + "\nthis is = = not toml\n", "malformed TOML")


def test_missing_file(tmp_path):
    with pytest.raises(InputError) as info:
        load_params(tmp_path / "nope.toml")
    assert "nope.toml" in str(info.value)


def test_replace_validates():
    params = load_params()
    assert params.replace(pad_gap_m=1e-4).pad_gap_m == 1e-4
    with pytest.raises(InputError):
        params.replace(caliper_mass_kg=-3.0)
    with pytest.raises(InputError):
        params.replace(no_such_key=1.0)
