"""The fuzzy PI's 2-D table: within 1 LSB of the float product-sum-gravity surface at
every raw input pair, its numpy twin equal to the scalar lookup, the artifact a rebuild."""

from __future__ import annotations

import json

import numpy as np
import pytest

from firmware_model.errors import InputError
from firmware_model.fuzzy_design import SET_NAMES
from firmware_model.fuzzy_pi import FuzzyPiLookup
from firmware_model.fuzzy_pi_design import load_pi_design
from firmware_model.fuzzy_pi_float import memberships, surface_grid_v, surface_v
from firmware_model.fuzzy_pi_table import (DEFAULT_PI_TABLE_PATH, breakpoints, build_pi_table,
                                           load_pi_table, main, table_to_json)
from firmware_model.scaling import VOLTAGE


@pytest.fixture(scope="module")
def design():
    return load_pi_design()


@pytest.fixture(scope="module")
def lookup(design):
    return FuzzyPiLookup(load_pi_table(None, design.sha256()))


def test_every_raw_input_pair_is_within_one_lsb_of_the_float_surface(design, lookup):
    """Exhaustive over the input universes (every error raw x every integral raw); the
    bound by construction is 1/2 + 2^-(frac_bits+1) LSB (entry and result rounding)."""
    e_all = np.arange(design.error.peaks_raw[0], design.error.peaks_raw[-1] + 1)
    z_all = np.arange(design.integral.peaks_raw[0], design.integral.peaks_raw[-1] + 1)
    worst = 0.0
    for start in range(0, len(e_all), 256):
        e = e_all[start:start + 256]
        ref_lsb = surface_grid_v(design, e * design.error.raw_lsb,
                                 z_all * design.integral.raw_lsb) / VOLTAGE.lsb
        got = lookup.voltage_raw_array(e[:, None], z_all[None, :])
        worst = max(worst, float(np.max(np.abs(got - ref_lsb))))
    print(f"max |integer - float| = {worst:.4f} LSB over {len(e_all) * len(z_all)} pairs")
    assert worst <= 0.5 + 2.0 ** -(design.table.frac_bits + 1) + 1e-9
    assert worst <= 1.0


def test_the_numpy_twin_is_the_scalar_lookup_on_a_random_sample(design, lookup):
    rng = np.random.default_rng(18)
    e = rng.integers(-2 * design.error.peaks_raw[-1], 2 * design.error.peaks_raw[-1], 4000)
    z = rng.integers(-2 * design.integral.peaks_raw[-1], 2 * design.integral.peaks_raw[-1], 4000)
    e[:4] = design.error.peaks_raw[-1], design.error.peaks_raw[0], 0, 1  # the edges
    z[:4] = design.integral.peaks_raw[0], design.integral.peaks_raw[-1], -1, 0
    twin = lookup.voltage_raw_array(e, z)
    assert [lookup.voltage_raw(int(a), int(b)) for a, b in zip(e, z)] == twin.tolist()


def test_inputs_saturate_at_the_outermost_peaks(design, lookup):
    e_max, z_max = design.error.peaks_raw[-1], design.integral.peaks_raw[-1]
    for z in (-z_max, 0, 123, z_max):
        assert lookup.voltage_raw(10 * e_max, z) == lookup.voltage_raw(e_max, z)
        assert lookup.voltage_raw(-10 * e_max, z) == lookup.voltage_raw(-e_max, z)
    assert lookup.voltage_raw(0, 5 * z_max) == lookup.voltage_raw(0, z_max)


def test_the_sets_are_partitions_of_unity_crossing_at_one_half(design):
    x = np.linspace(-2 * design.error.peaks[-1], 2 * design.error.peaks[-1], 20_001)
    mu = memberships(x, design.error.peaks)
    assert np.allclose(mu.sum(axis=1), 1.0) and np.max(np.count_nonzero(mu, axis=1)) <= 2
    p = np.array(design.error.peaks)
    assert np.allclose(memberships((p[:-1] + p[1:]) / 2, p)[np.arange(6), np.arange(6)], 0.5)


def test_the_rule_table_is_the_standard_diagonal(design):
    for i, row in enumerate(design.rules):
        assert row == tuple(min(max(i + j - 3, 0), 6) for j in range(7)), SET_NAMES[i]


def test_the_surface_is_the_weighted_average_of_the_fired_singletons(design):
    """At the peaks the surface is the rule's singleton; elsewhere the grid and the
    element-wise forms agree."""
    grid = surface_grid_v(design, np.array(design.error.peaks), np.array(design.integral.peaks))
    assert np.allclose(grid, np.array(design.consequents_v()))
    e, z = np.array([100.0, -2000.0, 450.0]), np.array([2.5, -7.0, 19.0])
    assert np.allclose(surface_v(design, e, z), np.diag(surface_grid_v(design, e, z)))


def test_breakpoints_hold_every_peak_in_power_of_two_cells(design):
    bp = breakpoints(design.error.peaks_raw, 9)
    assert set(design.error.peaks_raw) <= set(bp)
    widths = np.diff(bp)
    assert np.all(widths > 0) and np.all(widths & (widths - 1) == 0) and widths.max() <= 512
    assert breakpoints((0, 768), 12) == (0, 512, 768)


def test_the_packaged_table_is_a_rebuild_of_the_design(design):
    text = table_to_json(build_pi_table(design), design.source)
    assert DEFAULT_PI_TABLE_PATH.read_text(encoding="utf-8") == text
    assert main(["--check"]) == 0


def test_a_corrupt_or_stale_table_is_rejected(design, tmp_path):
    doc = json.loads(DEFAULT_PI_TABLE_PATH.read_text(encoding="utf-8"))
    doc["values"][7] += 1
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(doc), encoding="utf-8")
    with pytest.raises(InputError, match="checksum mismatch"):
        load_pi_table(bad)
    with pytest.raises(InputError, match="different design"):
        load_pi_table(None, "0" * 64)
    assert main(["--check", "--out", str(bad)]) == 1
