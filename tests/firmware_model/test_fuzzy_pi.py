"""The two-input fuzzy PI law: integer vs float (random errors and the closed loop),
the band, anti-windup, reset, saturation and the integer-only step."""

from __future__ import annotations

import inspect

import numpy as np
import pytest

from firmware_model.controllers import make_ecu_controller
from firmware_model.fuzzy_pi import FixedFuzzyPiController
from firmware_model.fuzzy_pi_float import FloatFuzzyPiController
from firmware_model.scaling import SUPPLY_LIMIT_RAW
from hil.scenarios import SCENARIOS
from hil.sim.closed_loop import ForceErrorCycle, run_closed_loop
from plant.corner import BrakeCorner


@pytest.fixture(scope="module")
def fixed():
    return FixedFuzzyPiController.load()


def fresh(law):
    law.reset()
    return law


def test_integer_law_tracks_the_float_reference_on_a_random_error_sequence(fixed):
    rng = np.random.default_rng(5)
    ref, law = FloatFuzzyPiController(fixed.design), fresh(fixed)
    worst, e = 0, 0
    for k in range(3000):
        e = int(np.clip(e + rng.integers(-60, 61), -1500, 1500)) if k % 500 else 5000
        request = 0 if 1000 <= k < 1010 else 10_000
        worst = max(worst, abs(law.step(e, request) - ref.step(e, request)))
    # the table is within 1 LSB of the surface; the integral's 0.01 V rounding adds <= 1
    assert worst <= 2


@pytest.mark.parametrize("scenario", ["paper-fig7", "release"])
def test_integer_and_float_closed_loops_agree(fixed, scenario):
    sc, corner = SCENARIOS[scenario], BrakeCorner()
    a = run_closed_loop(sc, ForceErrorCycle(fresh(fixed)), corner)
    b = run_closed_loop(sc, ForceErrorCycle(FloatFuzzyPiController(fixed.design)), corner)
    assert float(np.max(np.abs(a.clamp_force_n - b.clamp_force_n))) <= 0.002 * sc.peak_n
    assert int(np.max(np.abs(a.voltage_raw - b.voltage_raw))) <= 20  # 0.2 V


def test_the_integral_acts_only_inside_the_band_and_holds_the_brake(fixed):
    law, band = fresh(fixed), fixed.design.integrator.band_n
    for _ in range(50):
        law.step(band + 1, 10_000)
    assert law.integ_acc == 0
    for _ in range(50):
        law.step(100, 10_000)
    assert law.integ_acc == 50 * 100 * fixed.design.integrator.ki_num
    # at zero error the command is the integral's voltage alone, not 0 V
    assert law.step(0, 10_000) > 0 and fixed.lookup.voltage_raw(0, 0) == 0


def test_no_windup_at_the_supply_limit(fixed):
    law = fresh(fixed)
    for _ in range(20_000):
        v = law.step(900, 10_000)
    assert v == SUPPLY_LIMIT_RAW
    held = law.integ_acc
    assert held < SUPPLY_LIMIT_RAW << fixed.design.integrator.acc_frac  # stopped, not wound up
    for _ in range(100):
        law.step(900, 10_000)
    assert law.integ_acc == held
    # the error reverses: the integral unwinds at once (it was not stored beyond the limit)
    law.step(-300, 10_000)
    assert law.integ_acc < held


def test_a_zero_request_and_reset_clear_the_integral(fixed):
    law = fresh(fixed)
    for _ in range(100):
        law.step(200, 10_000)
    assert law.integ_acc > 0
    law.step(-50, 0)
    assert law.integ_acc == 0
    law.step(200, 10_000)
    law.reset()
    assert law.integ_acc == 0


def test_the_ecu_registry_builds_it_with_the_request_and_reset():
    law = make_ecu_controller("fuzzy-pi")
    assert isinstance(law, FixedFuzzyPiController) and law.takes_request
    assert callable(law.reset)


@pytest.mark.parametrize("error_raw", [-(1 << 31), -70_000, 70_000, (1 << 31) - 1])
def test_any_int32_error_gives_the_supply_limit(fixed, error_raw):
    law = fresh(fixed)
    assert abs(law.step(error_raw, 10_000)) == SUPPLY_LIMIT_RAW


def test_the_integer_path_has_no_float_operation():
    for fn in (FixedFuzzyPiController.step, type(FixedFuzzyPiController.load().lookup).voltage_raw,
               type(FixedFuzzyPiController.load().lookup)._cell):
        source = inspect.getsource(fn)
        for token in ("float", "/", "math.", "round(", "np."):
            assert token not in source.replace("//", "").replace("round_shift(", ""), fn
