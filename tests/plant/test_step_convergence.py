"""Halving the RK4 step changes the Fig. 4 events by less than 0.1 ms."""

from __future__ import annotations

from plant.corner import default_step_s
from plant.openloop import PROFILES, run_profile
from plant.params import load_params


def test_halving_the_step_moves_events_less_than_0_1_ms():
    params = load_params()
    dt = default_step_s(params)
    full = run_profile(params, PROFILES["paper-fig4"], dt)
    half = run_profile(params, PROFILES["paper-fig4"], dt / 2)
    for a, b in ((full.gap_closed_s, half.gap_closed_s),
                 (full.gap_reopened_s, half.gap_reopened_s)):
        assert len(a) == len(b) == 1
        assert abs(a[0] - b[0]) < 1e-4
    peak_full = full.clamp_force_n.max()
    assert abs(peak_full - half.clamp_force_n.max()) < 1e-3 * peak_full
