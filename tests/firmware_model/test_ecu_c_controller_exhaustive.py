"""The C fuzzy step and the C stiffness lookup equal the Python model at every input.

Fuzzy: every raw force error in [input_min - 10, input_max + 10] plus the int32
extremes, for the packaged table and a one-region table without fold; stiffness:
every spindle raw in [-30000, 30000] (the signal's range and beyond the table's ends)
for the packaged table. The C side runs one loop over a numpy buffer
(``ecu_c_fuzzy_steps`` / ``ecu_c_stiffness_lookups`` of the binding).
"""

from __future__ import annotations

import numpy as np
import pytest

from firmware_model.ecu_c import c_ecu_unavailable, c_fuzzy_table, c_stiffness_table
from firmware_model.fuzzy_fixed import FixedFuzzyController
from firmware_model.fuzzy_tables import FuzzyTable
from firmware_model.stiffness_table import SPINDLE_RAW_MAX, SPINDLE_RAW_MIN, default_table

pytestmark = pytest.mark.skipif(c_ecu_unavailable() is not None, reason=str(c_ecu_unavailable()))

INT32_MIN, INT32_MAX = -(1 << 31), (1 << 31) - 1


def _lib():
    from firmware_model._ecu_c import ffi, lib
    return ffi, lib


def _c_fuzzy(table: FuzzyTable, inputs: np.ndarray) -> np.ndarray:
    ffi, lib = _lib()
    t, _keep = c_fuzzy_table(table)
    assert lib.fuzzy_table_check(t) == 0
    out = np.zeros_like(inputs)
    lib.ecu_c_fuzzy_steps(t, ffi.from_buffer("int32_t[]", inputs), ffi.from_buffer("int32_t[]", out),
                          len(inputs))
    return out


def _inputs(table: FuzzyTable) -> np.ndarray:
    span = np.arange(table.input_min_raw - 10, table.input_max_raw + 11, dtype=np.int32)
    extremes = np.array([INT32_MIN, INT32_MIN + 1, -(1 << 30), (1 << 30), INT32_MAX - 1, INT32_MAX],
                        dtype=np.int32)
    return np.concatenate([span, extremes])


def _assert_equal(table: FuzzyTable) -> int:
    ctl = FixedFuzzyController(table)
    inputs = _inputs(table)
    got = _c_fuzzy(table, inputs)
    want = np.array([ctl.step(int(e)) for e in inputs], dtype=np.int32)
    bad = np.flatnonzero(got != want)
    assert bad.size == 0, (f"{bad.size} of {inputs.size} inputs differ, first at e={int(inputs[bad[0]])}: "
                           f"C {int(got[bad[0]])}, Python {int(want[bad[0]])}")
    return inputs.size


def test_packaged_table_every_input() -> None:
    table = FixedFuzzyController.load().table
    n = _assert_equal(table)
    assert n == table.input_max_raw - table.input_min_raw + 21 + 6


def test_one_region_table_without_fold_every_input() -> None:
    """Another table layout (no fold, one region, negative origin, asymmetric output
    range, negative entries) through the same C code."""
    lo, hi, s, f = -1000, 1500, 4, 6
    n = ((hi - lo) >> s) + 2
    values = tuple(((i * 37) % 101 - 50) * 40 * (1 if i % 3 else -1) for i in range(n))
    table = FuzzyTable(lo, hi, lo, False, 0, 0, s, f, -1800, 2100, values, "0" * 64)
    _assert_equal(table)


def test_the_c_check_rejects_a_table_the_python_loader_rejects() -> None:
    _ffi, lib = _lib()
    good = FixedFuzzyController.load().table
    short = FuzzyTable(*(getattr(good, k) for k in ("input_min_raw", "input_max_raw", "origin_raw",
                                                    "fold_odd", "split_raw", "fine_log2", "spacing_log2",
                                                    "frac_bits", "output_min_raw", "output_max_raw")),
                       good.values[:-1], good.design_sha256)
    t, _keep = c_fuzzy_table(short)
    assert lib.fuzzy_table_check(t) == -1
    t, _keep = c_fuzzy_table(good)
    assert lib.fuzzy_table_check(t) == 0


def test_stiffness_lookup_every_spindle_position() -> None:
    ffi, lib = _lib()
    table = default_table()
    t, _keep = c_stiffness_table(table)
    assert lib.stiffness_table_check(t) == 0
    inputs = np.arange(SPINDLE_RAW_MIN, SPINDLE_RAW_MAX + 1, dtype=np.int32)
    out = np.zeros_like(inputs)
    lib.ecu_c_stiffness_lookups(t, ffi.from_buffer("int32_t[]", inputs), ffi.from_buffer("int32_t[]", out),
                                len(inputs))
    want = np.array([table.force_raw(int(z)) for z in inputs], dtype=np.int32)
    bad = np.flatnonzero(out != want)
    assert bad.size == 0, f"{bad.size} positions differ, first at {int(inputs[bad[0]])}"
    # the interesting part is covered: below the origin, the whole curve, beyond the end
    assert inputs[0] < table.origin_raw and table.end_raw < inputs[-1]
    assert len(set(want.tolist())) > len(table.values)
