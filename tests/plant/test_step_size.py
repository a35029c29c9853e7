"""The step follows from the fastest linearised mode, and that limit is real."""

from __future__ import annotations

import numpy as np

from plant.integrator import (RK4_REAL_AXIS_LIMIT, STEP_SAFETY, choose_step_s,
                              eigen_analysis, fastest_mode)
from plant.openloop import PROFILES, run_profile
from plant.params import load_params


def test_linearised_model_is_stable_and_its_fastest_mode_is_a_gear_mode():
    params = load_params()
    eig = eigen_analysis(params)
    assert set(eig) == {"gap", "contact", "stick"}
    for values in eig.values():
        assert np.all(values.real <= 1e-6 * np.max(np.abs(values)))
    lam, _, mode = fastest_mode(params)
    assert 1e4 < lam < 1e7
    assert abs(mode.imag) / (2 * np.pi) > 5e3            # an oscillatory mesh mode, > 5 kHz


def test_chosen_step_is_below_the_limit_and_divides_one_ms():
    params = load_params()
    lam, _, _ = fastest_mode(params)
    dt = choose_step_s(params)
    assert dt <= STEP_SAFETY * RK4_REAL_AXIS_LIMIT / lam
    n = 1e-3 / dt
    assert abs(n - round(n)) < 1e-9
    # the largest such step: one step fewer per ms would break the bound
    assert 1e-3 / (round(n) - 1) > STEP_SAFETY * RK4_REAL_AXIS_LIMIT / lam


def test_stability_limit_predicts_divergence():
    """Below the computed RK4 limit Fig. 4 runs; well above it the integration blows up."""
    params = load_params()
    lam, _, _ = fastest_mode(params)
    dt_max = RK4_REAL_AXIS_LIMIT / lam
    stable = run_profile(params, PROFILES["paper-fig4"], 0.9 * dt_max)
    assert np.all(np.isfinite(stable.states))
    try:
        unstable = run_profile(params, PROFILES["paper-fig4"], 1.5 * dt_max)
    except FloatingPointError:
        return
    assert not np.all(np.abs(unstable.states[:, 9]) < 1.0), "expected divergence above the limit"
