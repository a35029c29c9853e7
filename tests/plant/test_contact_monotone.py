"""In contact, clamp force rises monotonically with spindle travel."""

from __future__ import annotations

import numpy as np

from plant.corner import BrakeCorner
from plant.params import load_params


def test_force_rises_with_spindle_travel_during_apply():
    """Fig. 4's apply phase sampled like the ECU (1 ms): z_s and F rise together."""
    params = load_params()
    corner = BrakeCorner(params)
    z, f = [], []
    for _ in range(200):
        corner.advance(20.0, 1e-3)
        s = corner.sensors()
        if s.spindle_position_m > params.pad_gap_m:
            z.append(s.spindle_position_m)
            f.append(s.clamp_force_n)
    z_arr, f_arr = np.array(z), np.array(f)
    assert len(z_arr) > 100
    assert np.all(np.diff(z_arr) > 0)
    order = np.argsort(z_arr)
    assert np.all(np.diff(f_arr[order]) > 0)
    assert f_arr[-1] > 20e3


def test_quasi_static_pad_force_is_monotone_in_travel():
    """F(z_s) at rest (the pad law of eqs 13-14) is strictly increasing beyond BG."""
    from plant.model import clamp_force_n, pack_params, rest_state

    params = load_params()
    p = pack_params(params)
    forces = []
    for travel in np.linspace(0.0, 3e-4, 31):
        x = rest_state()
        x[9] = params.pad_gap_m + travel
        forces.append(clamp_force_n(x, p))
    assert forces[0] == 0.0
    assert np.all(np.diff(forces) > 0)
