"""Sensor models: ideal readings are the model quantities; noise is seeded."""

from __future__ import annotations

import pytest

from plant.corner import BrakeCorner
from plant.model import I_I, I_TH_S, I_W_S, I_Z_S, clamp_force_n
from plant.params import load_params
from plant.sensors import NoisySensors, SensorNoise


def test_ideal_readings_are_the_model_quantities():
    corner = BrakeCorner(load_params())
    corner.advance(20.0, 0.12)
    x = corner.state
    s = corner.sensors()
    assert s.motor_current_a == x[I_I]
    assert s.motor_speed_rad_s == x[I_W_S]
    assert s.motor_angle_rad == x[I_TH_S]
    assert s.spindle_position_m == x[I_Z_S]
    assert s.clamp_force_n == clamp_force_n(x, corner.packed_params) > 1000.0


def test_noisy_sensors_are_reproducible_and_noisy():
    params = load_params()
    noise = SensorNoise(clamp_force_n=20.0, motor_current_a=0.05)
    readings = []
    for _ in range(2):
        corner = BrakeCorner(params, sensors=NoisySensors(noise, seed=7))
        corner.advance(20.0, 0.12)
        readings.append([corner.sensors() for _ in range(5)])
    assert readings[0] == readings[1]
    forces = [r.clamp_force_n for r in readings[0]]
    assert len(set(forces)) == 5
    ideal = BrakeCorner(params)
    ideal.advance(20.0, 0.12)
    assert readings[0][0].motor_speed_rad_s == ideal.sensors().motor_speed_rad_s
    assert readings[0][0].clamp_force_n != ideal.sensors().clamp_force_n


def test_negative_noise_level_rejected():
    with pytest.raises(ValueError):
        NoisySensors(SensorNoise(clamp_force_n=-1.0))
