"""BrakeCorner: the API the ECU loop and the corner process use (1 ms, voltage held)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from firmware_model.errors import InputError
from plant.corner import BrakeCorner
from plant.params import load_params
from plant.sensors import SensorReadings


@pytest.fixture(scope="module")
def corner() -> BrakeCorner:
    return BrakeCorner(load_params())


def test_default_step_divides_the_control_period(corner):
    steps_per_ms = 1e-3 / corner.dt_s
    assert abs(steps_per_ms - round(steps_per_ms)) < 1e-9
    assert 1e-6 < corner.dt_s < 2e-5


def test_advance_moves_time_and_state(corner):
    corner.reset()
    for _ in range(10):
        corner.advance(20.0, 1e-3)
    assert corner.time_s == pytest.approx(0.01, abs=1e-12)
    s = corner.sensors()
    assert isinstance(s, SensorReadings)
    assert s.motor_current_a > 0.5
    assert s.motor_speed_rad_s > 10.0
    assert s.motor_angle_rad > 0.0
    assert s.clamp_force_n == 0.0       # still in the gap at 10 ms


def test_one_ms_chunks_equal_one_long_advance(corner):
    corner.reset()
    for _ in range(20):
        corner.advance(20.0, 1e-3)
    chunked = corner.state
    corner.reset()
    corner.advance(20.0, 0.02)
    np.testing.assert_array_equal(chunked, corner.state)


def test_state_is_a_copy_and_reset_returns_to_rest(corner):
    corner.reset()
    corner.advance(20.0, 5e-3)
    snapshot = corner.state
    snapshot[:] = 0.0
    assert corner.state[2] != 0.0
    corner.reset()
    assert corner.time_s == 0.0
    assert not np.any(corner.state)


def test_readings_are_frozen(corner):
    with pytest.raises(dataclasses.FrozenInstanceError):
        corner.sensors().clamp_force_n = 1.0  # type: ignore[misc]


def test_partial_step_remainder_is_integrated(corner):
    corner.reset()
    corner.advance(20.0, 2.5 * corner.dt_s)
    assert corner.time_s == pytest.approx(2.5 * corner.dt_s, rel=1e-12)


@pytest.mark.parametrize("voltage, duration", [(float("nan"), 1e-3), (1.0, -1e-3),
                                               (1.0, float("inf"))])
def test_bad_advance_arguments_are_input_errors(corner, voltage, duration):
    with pytest.raises(InputError):
        corner.advance(voltage, duration)


def test_diverging_step_is_reported():
    corner = BrakeCorner(load_params(), dt_s=2e-4)
    with pytest.raises(FloatingPointError):
        corner.advance(20.0, 0.2)
