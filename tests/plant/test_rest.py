"""Zero voltage from the released rest state leaves every state exactly at rest."""

from __future__ import annotations

import numpy as np

from plant.corner import BrakeCorner
from plant.params import load_params


def test_zero_voltage_from_rest_stays_at_rest():
    corner = BrakeCorner(load_params())
    for _ in range(200):
        corner.advance(0.0, 1e-3)
    assert corner.time_s > 0.199
    np.testing.assert_array_equal(corner.state, np.zeros_like(corner.state))
    s = corner.sensors()
    assert (s.clamp_force_n, s.motor_speed_rad_s, s.motor_current_a, s.motor_angle_rad,
            s.spindle_position_m) == (0.0, 0.0, 0.0, 0.0, 0.0)


def test_a_voltage_does_move_it():
    """The counterpart: the same corner does leave rest under a voltage."""
    corner = BrakeCorner(load_params())
    corner.advance(20.0, 0.01)
    assert np.count_nonzero(corner.state) >= 8
