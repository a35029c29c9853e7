"""The fuzzy map on the predicted error plus a band-limited integral: integer vs float,
the band, anti-windup, reset and saturation."""

from __future__ import annotations

import numpy as np
import pytest

from firmware_model.fixedpoint import round_shift
from firmware_model.fuzzy_fixed import FixedFuzzyController
from firmware_model.fuzzy_rate import (FixedFuzzyRateController, FloatFuzzyRateController,
                                       RateBandDesign)
from firmware_model.scaling import SUPPLY_LIMIT_RAW, VOLTAGE


@pytest.fixture(scope="module")
def table():
    return FixedFuzzyController.load()


def test_integer_law_tracks_the_float_reference_on_a_random_error_sequence(table):
    rng = np.random.default_rng(7)
    fixed, ref = FixedFuzzyRateController(table_controller=table), FloatFuzzyRateController()
    worst = 0
    e = 0
    for k in range(3000):
        e = int(np.clip(e + rng.integers(-60, 61), -2000, 2000)) if k % 500 else 5000
        request = 0 if 1000 <= k < 1010 else 10_000
        worst = max(worst, abs(fixed.step(e, request) - ref.step(e, request)))
    # the map differs by <= 1 LSB (the table proof) and the integrals by their own rounding
    assert worst <= 2


def test_without_a_change_of_error_it_is_the_paper_map_plus_the_integral(table):
    law = FixedFuzzyRateController(table_controller=table)
    assert law.step(600, 10_000) == table.step(600)  # outside the band, no previous force
    assert law.integ_acc == 0
    u = law.step(600, 10_000)  # the force stalls: the integral at the band's edge rate
    assert law.integ_acc == law.design.band_n << law.design.ki_shift
    assert u == table.step(600) + round_shift(law.integ_acc, law.design.acc_frac)


def test_the_change_of_error_acts_two_cycles_ahead(table):
    law = FixedFuzzyRateController(table_controller=table)
    law.step(3000, 10_000)
    # the force rose 300 N in one cycle: the map sees 2700 - 2 * 300 = 2100 N
    assert law.step(2700, 10_000) == table.step(2100)


def test_the_integral_acts_only_inside_the_band_or_on_a_stalled_force_and_holds_the_brake():
    design = RateBandDesign()
    law = FixedFuzzyRateController(design)
    for k in range(50):  # outside the band, the force moving by more than stall_n
        law.step(design.band_n + 1 + (k % 2) * (design.stall_n + 1), 10_000)
    assert law.integ_acc == 0
    law.step(design.band_n + 1 + design.stall_n, 10_000)  # moved by exactly stall_n
    assert law.integ_acc == design.band_n << design.ki_shift
    law.step(design.band_n + 1 + design.stall_n, 0)  # no request: nothing to hold
    assert law.integ_acc == 0
    for _ in range(50):
        law.step(100, 10_000)
    assert law.integ_acc == 50 * 100 * (1 << design.ki_shift)
    # at zero error the command is the integral alone (a holding voltage), not 0 V
    assert law.step(0, 10_000) > 0


def test_no_windup_at_the_supply_limit_and_a_zero_request_resets():
    law = FixedFuzzyRateController()
    for _ in range(20_000):
        v = law.step(400, 10_000)
    assert v == SUPPLY_LIMIT_RAW
    assert law.integ_acc < SUPPLY_LIMIT_RAW << law.design.acc_frac  # stopped at the limit
    law.step(0, 0)
    assert law.integ_acc == 0
    law.step(100, 10_000)
    law.reset()
    assert (law.integ_acc, law.have_prev) == (0, 0)


@pytest.mark.parametrize("error_raw", [-(1 << 31), -70_000, 70_000, (1 << 31) - 1])
def test_any_int32_error_gives_the_supply_limit(error_raw):
    law = FixedFuzzyRateController()
    assert abs(law.step(error_raw, 10_000)) == SUPPLY_LIMIT_RAW
    assert abs(law.step(error_raw, 10_000)) == SUPPLY_LIMIT_RAW


def test_the_integer_path_has_no_float_operation():
    import inspect

    source = inspect.getsource(FixedFuzzyRateController.step)
    for token in ("float", "/", "math.", "round("):
        assert token not in source.replace("//", "")


def map_raw(ctl: FixedFuzzyRateController | FloatFuzzyRateController, error_n: int) -> int:
    """The fuzzy map's voltage at ``error_n`` as the controller's own map gives it."""
    if isinstance(ctl, FixedFuzzyRateController):
        return ctl.map.step(error_n)
    return int(np.round(ctl.fuzzy.voltage_v(error_n) / VOLTAGE.lsb))


def integral_raw(ctl: FixedFuzzyRateController | FloatFuzzyRateController) -> int:
    if isinstance(ctl, FixedFuzzyRateController):
        return round_shift(ctl.integ_acc, ctl.design.acc_frac)
    return int(np.round(ctl.integral_v / VOLTAGE.lsb))


@pytest.mark.parametrize("cls", [FixedFuzzyRateController, FloatFuzzyRateController])
def test_a_new_request_is_no_derivative_kick(cls):
    """The prediction differentiates the measured force, not the error: a request step
    at a constant force feeds the map the new error itself (the old error-rate form fed
    it e + 2 x the step: a one-cycle spike at every 10 ms request frame)."""
    ctl = cls()
    for _ in range(3):  # force 4000 N held
        ctl.step(1000, 5000)
    kicked = ctl.step(1600, 5600)  # the request rises by 600 N, the force stays at 4000 N
    # the map sees the new error itself, 1600 N (plus the integral of the stalled force)
    assert kicked == map_raw(ctl, 1600) + integral_raw(ctl)
    moving = cls()
    for force in (4000, 4100):  # the force rising by 100 N per cycle: predicted 2 ms ahead
        out = moving.step(5600 - force, 5600)
    assert out == cls().step(1500 - 200, 5600)
