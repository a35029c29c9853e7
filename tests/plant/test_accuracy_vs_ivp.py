"""The compiled fixed-step RK4 against scipy's LSODA (tight tolerances) on Fig. 4:
clamp force within 1 % of its peak over the whole trajectory, gap events within 1 ms."""

from __future__ import annotations

import numpy as np
import pytest

from plant.openloop import PROFILES, run_profile
from plant.params import load_params
from plant.reference_ivp import simulate_ivp


@pytest.fixture(scope="module")
def both():
    params = load_params()
    profile = PROFILES["paper-fig4"]
    rk4 = run_profile(params, profile)
    ivp = simulate_ivp(params, list(profile.segments), method="LSODA", rtol=1e-8)
    return rk4, ivp


def test_clamp_force_within_one_percent_of_peak(both):
    rk4, ivp = both
    peak = ivp.clamp_force_n.max()
    assert peak > 10e3
    rk4_on_ivp_grid = np.interp(ivp.t_s, rk4.t_s, rk4.clamp_force_n)
    error = np.max(np.abs(rk4_on_ivp_grid - ivp.clamp_force_n))
    assert error <= 0.01 * peak, f"max error {error:.1f} N vs peak {peak:.0f} N"


def test_gap_events_within_one_ms(both):
    rk4, ivp = both
    assert len(ivp.gap_closed_s) == len(rk4.gap_closed_s) == 1
    assert len(ivp.gap_reopened_s) == len(rk4.gap_reopened_s) == 1
    assert abs(rk4.gap_closed_s[0] - ivp.gap_closed_s[0]) < 1e-3
    assert abs(rk4.gap_reopened_s[0] - ivp.gap_reopened_s[0]) < 1e-3


def test_spindle_trajectory_agrees(both):
    rk4, ivp = both
    z_rk4 = np.interp(ivp.t_s, rk4.t_s, rk4.states[:, 9])
    assert np.max(np.abs(z_rk4 - ivp.states[:, 9])) < 0.01 * np.max(np.abs(ivp.states[:, 9]))
