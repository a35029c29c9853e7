"""Fuzzing the fuzzy design loader: any file -> FuzzyDesign or a one-line InputError."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_model.errors import InputError
from firmware_model.fuzzy_design import DEFAULT_DESIGN_PATH, FuzzyDesign, load_design

_HELPER = Path(__file__).with_name("toml_mutation.py")  # tests/fuzz is not on sys.path
_spec = importlib.util.spec_from_file_location("fuzz_toml_mutation", _HELPER)
assert _spec is not None and _spec.loader is not None
toml_mutation = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(toml_mutation)

FUZZ = toml_mutation.FUZZ
VALID_LINES = DEFAULT_DESIGN_PATH.read_text(encoding="utf-8").splitlines(keepends=True)


def _check(path: Path) -> None:
    design = toml_mutation.load_or_reject_in_one_line(load_design, path)
    if design is None:
        return
    assert isinstance(design, FuzzyDesign)
    for var in (design.input, design.output):
        assert var.lo < var.hi  # the loader's own invariant held


@pytest.fixture(scope="module")
def fuzz_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("fuzz_design")


@FUZZ
@given(content=toml_mutation.mutated_file(VALID_LINES))
def test_mutated_design_file_loads_or_is_rejected_in_one_line(fuzz_dir: Path, content: bytes) -> None:
    path = fuzz_dir / "design.toml"
    path.write_bytes(content)
    _check(path)


@settings(FUZZ, max_examples=500)
@given(content=st.binary(max_size=300))
def test_random_bytes_as_design_file_are_rejected_in_one_line(fuzz_dir: Path, content: bytes) -> None:
    path = fuzz_dir / "random.toml"
    path.write_bytes(content)
    with pytest.raises(InputError) as info:
        load_design(path)
    assert "\n" not in str(info.value) and str(path) in str(info.value)


def test_the_mutation_strategy_reaches_both_outcomes(fuzz_dir: Path) -> None:
    """Guards the fuzzer itself: unmutated loads, an unsorted universe is rejected."""
    path = fuzz_dir / "ok.toml"
    path.write_bytes("".join(VALID_LINES).encode())
    assert isinstance(load_design(path), FuzzyDesign)
    first = next(i for i, line in enumerate(VALID_LINES) if line.startswith("universe"))
    bad = list(VALID_LINES)
    bad[first] = "universe = [1.0, -1.0]\n"
    path.write_bytes("".join(bad).encode())
    with pytest.raises(InputError, match="unsorted"):
        load_design(path)
