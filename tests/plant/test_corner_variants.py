"""BrakeCorner's supply limit, its parameter change between periods, its true force."""

from __future__ import annotations

import numpy as np
import pytest

from firmware_model.errors import InputError
from plant.corner import BrakeCorner
from plant.params import load_params
from plant.sensors import NoisySensors, SensorNoise


def _run(corner: BrakeCorner, voltage_v: float, periods: int) -> np.ndarray:
    corner.reset()
    for _ in range(periods):
        corner.advance(voltage_v, 1e-3)
    return corner.state


def test_supply_clips_the_applied_voltage_both_ways():
    params = load_params()
    limited = BrakeCorner(params, supply_v=12.0)
    free = BrakeCorner(params)
    np.testing.assert_array_equal(_run(limited, 20.0, 30), _run(free, 12.0, 30))
    np.testing.assert_array_equal(_run(limited, -20.0, 5), _run(free, -12.0, 5))
    np.testing.assert_array_equal(_run(limited, 5.0, 5), _run(free, 5.0, 5))  # below: as is
    assert not np.array_equal(_run(free, 20.0, 30), _run(free, 12.0, 30))


@pytest.mark.parametrize("bad", [0.0, -12.0, float("nan"), float("inf"), True])
def test_supply_must_be_a_positive_voltage(bad):
    with pytest.raises(InputError, match="supply_v"):
        BrakeCorner(supply_v=bad)


def test_set_params_keeps_state_and_time_and_changes_the_force():
    params = load_params()
    corner = BrakeCorner(params)
    _run(corner, 20.0, 150)                     # in contact by 0.15 s
    before, t_before = corner.state, corner.time_s
    force_before = corner.clamp_force_n
    assert force_before > 5_000.0
    corner.set_params(params.replace(pad_n_per_m=params.pad_n_per_m * 0.8))
    np.testing.assert_array_equal(corner.state, before)
    assert corner.time_s == t_before
    assert corner.params.pad_n_per_m == pytest.approx(0.96e8)
    assert corner.clamp_force_n < force_before  # same deflection, softer pad


def test_set_params_refuses_a_set_the_step_cannot_integrate():
    params = load_params()
    corner = BrakeCorner(params)
    with pytest.raises(InputError, match="caliper_mass_kg"):
        corner.set_params(params.replace(caliper_mass_kg=1e-6))
    with pytest.raises(InputError, match="RK4 steps"):   # passes the physics check, not this step
        corner.set_params(params.replace(sun_planet_mesh_n_per_m=params.sun_planet_mesh_n_per_m * 4))
    with pytest.raises(InputError, match="PlantParams"):
        corner.set_params({"pad_n_per_m": 1.0})  # type: ignore[arg-type]
    assert corner.params == params


def test_clamp_force_is_the_model_force_without_sensor_noise():
    corner = BrakeCorner(sensors=NoisySensors(SensorNoise(clamp_force_n=50.0), seed=1))
    _run(corner, 20.0, 120)
    readings = [corner.sensors().clamp_force_n for _ in range(200)]
    assert corner.clamp_force_n > 1_000.0
    assert np.std(readings) == pytest.approx(50.0, rel=0.2)
    assert np.mean(readings) == pytest.approx(corner.clamp_force_n, abs=15.0)
