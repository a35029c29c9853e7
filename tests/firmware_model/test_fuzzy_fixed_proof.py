"""Exhaustive proof: every raw input through the integer step and the float reference.

Pins down, over every force-error raw value of the input universe and 1000 N beyond
each edge (plus the int32 extremes): |integer - float| <= 1 LSB of the voltage raw,
the integer map is monotone non-decreasing and exactly odd-symmetric, and it saturates
beyond the universe. Figures are printed with pytest -s.
"""

from __future__ import annotations

import numpy as np
import pytest

from firmware_model.fuzzy_design import load_design
from firmware_model.fuzzy_fixed import FixedFuzzyController
from firmware_model.fuzzy_float import FloatFuzzyController
from firmware_model.scaling import VOLTAGE

BEYOND_N = 1000


@pytest.fixture(scope="module")
def proof():
    fixed = FixedFuzzyController.load()
    ref = FloatFuzzyController(load_design())
    lo, hi = fixed.table.input_min_raw - BEYOND_N, fixed.table.input_max_raw + BEYOND_N
    inputs = range(lo, hi + 1)
    integer = np.array([fixed.step(e) for e in inputs], dtype=np.int64)  # the real step
    exact_lsb = np.array([ref.voltage_v(float(e)) for e in inputs]) / VOLTAGE.lsb
    return fixed, inputs, integer, exact_lsb


def test_integer_step_is_within_one_lsb_of_the_float_reference(proof):
    fixed, inputs, integer, exact_lsb = proof
    error = integer - exact_lsb
    max_lsb = float(np.max(np.abs(error)))
    rms_lsb = float(np.sqrt(np.mean(error**2)))
    print(f"\nexhaustive proof over {len(inputs)} inputs [{inputs.start}, {inputs.stop - 1}] N: "
          f"max error {max_lsb:.4f} LSB = {max_lsb * VOLTAGE.lsb * 1000:.3f} mV, "
          f"RMS {rms_lsb:.4f} LSB = {rms_lsb * VOLTAGE.lsb * 1000:.3f} mV, "
          f"table {fixed.table.size_bytes} bytes ({len(fixed.table.values)} int32 entries, "
          f"spacing {1 << fixed.table.fine_log2} N below {fixed.table.split_raw} N, "
          f"{1 << fixed.table.spacing_log2} N above)")
    assert max_lsb <= 1.0


def test_integer_map_is_monotone_non_decreasing(proof):
    _, _, integer, _ = proof
    assert np.all(np.diff(integer) >= 0)


def test_integer_map_is_exactly_odd_symmetric(proof):
    _, inputs, integer, _ = proof
    assert inputs.start == -(inputs.stop - 1)
    assert np.array_equal(integer, -integer[::-1])
    assert integer[len(integer) // 2] == 0  # step(0) == 0


def test_inputs_beyond_the_universe_saturate_to_the_edge_value(proof):
    fixed, _, integer, _ = proof
    assert np.all(integer[: BEYOND_N + 1] == integer[BEYOND_N])
    assert np.all(integer[-BEYOND_N - 1 :] == integer[-BEYOND_N - 1])
    edge = fixed.step(fixed.table.input_max_raw)
    for e in (2**31 - 1, 65_535, 50_001):
        assert fixed.step(e) == edge and fixed.step(-e) == -edge
    assert fixed.step(-(2**31)) == -edge
    assert VOLTAGE.valid_min <= -edge and edge <= VOLTAGE.valid_max
