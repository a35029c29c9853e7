"""The PI law: integer vs float agreement, clamping anti-windup, reset, saturation."""

from __future__ import annotations

import numpy as np
import pytest

from firmware_model.pi_control import FixedPiController, FloatPiController, PiGains
from firmware_model.scaling import SUPPLY_LIMIT_RAW


def test_default_gains_are_the_tuned_linear_pi():
    g = PiGains()
    assert g.kp_v_per_n == pytest.approx(0.00625)
    assert g.ki_v_per_n_s == pytest.approx(0.1245, rel=1e-3)


def test_integer_law_is_within_one_lsb_of_the_float_reference_on_random_sequences():
    rng = np.random.default_rng(18)
    fixed, ref = FixedPiController(), FloatPiController()
    worst = 0
    for k in range(20_000):
        # errors of every size, with long one-signed runs that drive the integrator
        # into its clamp, and zero requests that reset it
        e = int(rng.integers(-3000, 3001)) if k % 1000 < 700 else int(rng.integers(0, 40_000))
        request = 0 if k % 2500 < 50 else 10_000
        worst = max(worst, abs(fixed.step(e, request) - ref.step(e, request)))
    assert worst <= 1


def test_integrator_does_not_wind_up_while_the_command_is_saturated():
    pi = FixedPiController()
    for _ in range(5000):  # a large error for 5 s: the output sits at the supply limit
        assert pi.step(20_000, 20_000) == SUPPLY_LIMIT_RAW
    held = pi.integ_acc
    # clamping: the integrator stopped where the command reached the limit, far below
    # what 5 s of integration would give (0.1245 V/(N s) * 20 kN * 5 s = 12 kV)
    assert abs(held) <= SUPPLY_LIMIT_RAW << pi.gains.acc_frac
    assert held < (SUPPLY_LIMIT_RAW << pi.gains.acc_frac)
    # and the error reversing pulls the command off the limit at once
    assert pi.step(-2000, 20_000) < SUPPLY_LIMIT_RAW


def test_a_zero_request_resets_the_integrator_and_reset_clears_it():
    pi = FixedPiController()
    for _ in range(200):
        pi.step(300, 10_000)
    assert pi.integ_acc > 0
    assert pi.step(-5, 0) == pi.step(-5, 0)  # no memory while the request is 0
    assert pi.integ_acc == -5 * pi.gains.ki_num
    pi.step(300, 10_000)
    pi.reset()
    assert pi.integ_acc == 0


@pytest.mark.parametrize("error_raw", [-(1 << 31), -65_536, 65_536, (1 << 31) - 1])
def test_output_saturates_to_the_supply_for_any_int32_error(error_raw):
    pi = FixedPiController()
    v = pi.step(error_raw, 10_000)
    assert v == (SUPPLY_LIMIT_RAW if error_raw > 0 else -SUPPLY_LIMIT_RAW)
    assert abs(pi.integ_acc) <= SUPPLY_LIMIT_RAW << pi.gains.acc_frac


@pytest.mark.parametrize("field", ["kp_num", "ki_num", "kp_shift", "acc_frac"])
def test_gains_outside_their_integer_range_are_refused(field):
    with pytest.raises(ValueError, match=field):
        PiGains(**{field: 1 << 12})
