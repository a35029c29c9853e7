"""Fuzzing the plant parameter loader: any file -> PlantParams or a one-line InputError."""

from __future__ import annotations

import string
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from firmware_model.errors import InputError
from plant.params import DEFAULT_PARAMS_PATH, PlantParams, load_params

FUZZ = settings(
    max_examples=1500,
    deadline=None,
    derandomize=True,  # the same examples on every CI run; set HYPOTHESIS seeds locally to explore
    suppress_health_check=[HealthCheck.too_slow],
)

VALID_LINES = DEFAULT_PARAMS_PATH.read_text(encoding="utf-8").splitlines(keepends=True)
VALUE_LINES = [i for i, line in enumerate(VALID_LINES) if "=" in line and not line.lstrip().startswith("#")]

#: TOML value literals, well- and ill-formed, including the awkward numbers.
toml_values = st.one_of(
    st.sampled_from(["inf", "-inf", "nan", "+nan", "0", "-0.0", "1e400", "-1e-400", "true",
                     '""', "[]", "{}", "1979-05-27", "0x10", "1_000", "1__0", "01", ".5", "5.",
                     "[1.0, 2.0]", "{ a = 1 }", '"1.5"', "'''x'''", "", "=", "[", "\"\\q\""]),
    st.integers(min_value=-(2**70), max_value=2**70).map(str),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.text(alphabet=string.printable, max_size=12),
)


def _check(path: Path) -> None:
    try:
        params = load_params(path)
    except InputError as err:
        message = str(err)
        assert message and "\n" not in message, message
        assert str(path) in message, message
        return
    assert isinstance(params, PlantParams)
    assert all(v == v for v in params.as_array())  # nothing NaN got through


@st.composite
def mutated_file(draw: st.DrawFn) -> bytes:
    lines = list(VALID_LINES)
    for _ in range(draw(st.integers(1, 3))):
        op = draw(st.sampled_from(["value", "delete", "duplicate", "insert", "truncate", "key"]))
        i = draw(st.sampled_from(VALUE_LINES))
        if i >= len(lines):
            continue
        key = lines[i].split("=", 1)[0]
        if op == "value":
            lines[i] = f"{key}= {draw(toml_values)}\n"
        elif op == "delete":
            del lines[i]
        elif op == "duplicate":
            lines.insert(i, lines[i])
        elif op == "insert":
            lines.insert(i, draw(st.text(alphabet=string.printable, max_size=30)) + "\n")
        elif op == "key":
            lines[i] = draw(st.text(alphabet=string.ascii_letters + "_.[]", min_size=1, max_size=10)) + " = 1.0\n"
        else:
            cut = draw(st.integers(0, len("".join(lines))))
            lines = ["".join(lines)[:cut]]
    return "".join(lines).encode("utf-8")


@pytest.fixture(scope="module")
def fuzz_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("fuzz_params")


@FUZZ
@given(content=mutated_file())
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
