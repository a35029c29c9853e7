"""The float reference: exact centroid, saturation, agreement with scikit-fuzzy."""

from __future__ import annotations

import numpy as np
import pytest
import skfuzzy as fuzz

from firmware_model.fuzzy_design import SET_NAMES, Triangle, load_design, parse_design
from firmware_model.fuzzy_float import FloatFuzzyController, clipped_centroid

DESIGN = load_design()

SHOULDER_DESIGN = """
[inference]
[input]
universe = [-1000.0, 1000.0]
[input.sets]
NB = [-1000.0, -1000.0, -500.0]
NM = [-1000.0, -500.0, -200.0]
NS = [-500.0, -200.0, 0.0]
ZE = [-200.0, 0.0, 200.0]
PS = [0.0, 200.0, 500.0]
PM = [200.0, 500.0, 1000.0]
PB = [500.0, 1000.0, 1000.0]
[output]
universe = [-20.0, 20.0]
[output.sets]
NB = [-20.0, -20.0, -10.0]
NM = [-16.0, -10.0, -4.0]
NS = [-10.0, -4.0, 0.0]
ZE = [-4.0, 0.0, 4.0]
PS = [0.0, 4.0, 10.0]
PM = [4.0, 10.0, 16.0]
PB = [10.0, 20.0, 20.0]
[rules]
NB = "NB"
NM = "NS"
NS = "NS"
ZE = "ZE"
PS = "PM"
PM = "PB"
PB = "PB"
"""


def skfuzzy_voltage(design, x: float, points: int = 20_001) -> float:
    """The same Mamdani controller in scikit-fuzzy on a fine sampled output universe."""
    out = design.output
    y = np.linspace(out.lo, out.hi, points)
    x = min(max(x, design.input.lo), design.input.hi)
    aggregate = np.zeros_like(y)
    for in_set, out_name in zip(design.input.sets, design.rules):
        w = fuzz.trimf(np.array([x]), [in_set.a, in_set.b, in_set.c])[0]
        clipped = np.fmin(w, fuzz.trimf(y, list(_abc(out.set(out_name)))))
        aggregate = np.fmax(aggregate, clipped)
    return float(fuzz.defuzz(y, aggregate, "centroid"))


def _abc(tri: Triangle) -> tuple[float, float, float]:
    return tri.a, tri.b, tri.c


@pytest.mark.parametrize("design", [DESIGN, parse_design(SHOULDER_DESIGN)], ids=["default", "shoulders"])
def test_matches_scikit_fuzzy_within_0_1_percent_of_output_range(design):
    ref = FloatFuzzyController(design)
    span = design.input.hi - design.input.lo
    tolerance = 0.001 * (design.output.hi - design.output.lo)
    xs = np.linspace(design.input.lo - 0.1 * span, design.input.hi + 0.1 * span, 121)
    errors = [abs(ref.voltage_v(float(x)) - skfuzzy_voltage(design, float(x))) for x in xs]
    assert max(errors) <= tolerance


def test_single_full_triangle_centroid_is_the_mean_of_its_points():
    tri = Triangle(-2.0, 1.0, 7.0)
    assert clipped_centroid([tri], [1.0], -10.0, 10.0) == pytest.approx(2.0, abs=1e-12)


def test_clipped_triangle_centroid_matches_closed_form():
    # Trapezoid 0..4 clipped at 0.5 of a [0, 2, 4] triangle is symmetric: centroid 2
    assert clipped_centroid([Triangle(0, 2, 4)], [0.5], -10, 10) == pytest.approx(2.0, abs=1e-12)
    # Right-angled [0, 0, 3] triangle cut by the universe at 1: area 5/6, moment 4/9 ...
    c = clipped_centroid([Triangle(0, 0, 3)], [1.0], 0.0, 1.0)
    # mu = 1 - y/3 on [0, 1]: integral = 5/6, moment = 1/2 - 1/9 = 7/18
    assert c == pytest.approx((7 / 18) / (5 / 6), abs=1e-12)


def test_overlapping_clipped_sets_with_a_crossing_are_integrated_exactly():
    sets, weights = [Triangle(0, 2, 4), Triangle(2, 4, 6)], [0.8, 0.3]
    y = np.linspace(0, 6, 600_001)
    mu = np.fmax(np.fmin(0.8, fuzz.trimf(y, [0, 2, 4])), np.fmin(0.3, fuzz.trimf(y, [2, 4, 6])))
    assert clipped_centroid(sets, weights, 0, 6) == pytest.approx(
        float(fuzz.defuzz(y, mu, "centroid")), abs=1e-8)


def test_input_beyond_the_universe_saturates_and_always_fires():
    ref = FloatFuzzyController(DESIGN)
    lo, hi = DESIGN.input.lo, DESIGN.input.hi
    assert ref.voltage_v(10 * hi) == ref.voltage_v(hi)
    assert ref.voltage_v(10 * lo) == ref.voltage_v(lo)
    assert ref.voltage_v(1e300) == ref.voltage_v(hi)
    for x in np.linspace(lo, hi, 97):
        assert max(ref.firing_strengths(float(x))) > 0.0


def test_zero_error_gives_zero_volts_and_the_map_is_odd():
    ref = FloatFuzzyController(DESIGN)
    assert ref.voltage_v(0.0) == 0.0
    for x in (1.0, 123.0, 777.0, 2500.0):
        assert ref.voltage_v(-x) == pytest.approx(-ref.voltage_v(x), abs=1e-12)


def test_identity_rules_fire_the_same_named_output_set():
    ref = FloatFuzzyController(DESIGN)
    peak_ps = DESIGN.input.set("PS").b
    strengths = ref.firing_strengths(peak_ps)
    assert strengths[SET_NAMES.index("PS")] == 1.0 and sum(strengths) == 1.0


def test_raw_step_rounds_to_the_voltage_signal():
    ref = FloatFuzzyController(DESIGN)
    for e in (-5000, -37, 0, 5, 400, 2999):
        assert ref.step(e) == round(ref.voltage_v(float(e)) * 100)
        assert type(ref.step(e)) is int
