"""Fuzzing the plant parameter loader: any file -> PlantParams or a one-line InputError."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_model.errors import InputError
from plant.params import DEFAULT_PARAMS_PATH, PlantParams, load_params

_HELPER = Path(__file__).with_name("toml_mutation.py")  # tests/fuzz is not on sys.path
_spec = importlib.util.spec_from_file_location("fuzz_toml_mutation", _HELPER)
assert _spec is not None and _spec.loader is not None
toml_mutation = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(toml_mutation)

FUZZ = toml_mutation.FUZZ
VALID_LINES = DEFAULT_PARAMS_PATH.read_text(encoding="utf-8").splitlines(keepends=True)
VALUE_LINES = toml_mutation.value_line_indices(VALID_LINES)


def _check(path: Path) -> None:
    params = toml_mutation.load_or_reject_in_one_line(load_params, path)
    if params is None:
        return
    assert isinstance(params, PlantParams)
    assert all(v == v for v in params.as_array())  # nothing NaN got through


@pytest.fixture(scope="module")
def fuzz_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("fuzz_params")


@FUZZ
@given(content=toml_mutation.mutated_file(VALID_LINES))
def test_mutated_parameter_file_loads_or_is_rejected_in_one_line(fuzz_dir: Path, content: bytes) -> None:
    path = fuzz_dir / "params.toml"
    path.write_bytes(content)
    _check(path)


@settings(FUZZ, max_examples=500)
@given(content=st.binary(max_size=300))
def test_random_bytes_as_parameter_file_are_rejected_in_one_line(fuzz_dir: Path, content: bytes) -> None:
    path = fuzz_dir / "random.toml"
    path.write_bytes(content)
    with pytest.raises(InputError) as info:
        load_params(path)
    assert "\n" not in str(info.value) and str(path) in str(info.value)


def test_the_mutation_strategy_reaches_both_outcomes(fuzz_dir: Path) -> None:
    """Guards the fuzzer itself: unmutated loads, a NaN is rejected."""
    path = fuzz_dir / "ok.toml"
    path.write_bytes("".join(VALID_LINES).encode())
    assert isinstance(load_params(path), PlantParams)
    i = VALUE_LINES[0]
    bad = list(VALID_LINES)
    bad[i] = bad[i].split("=", 1)[0] + "= nan\n"
    path.write_bytes("".join(bad).encode())
    with pytest.raises(InputError, match="finite"):
        load_params(path)
