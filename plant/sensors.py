"""Sensor models of the brake corner: what the corner reports, from the model state.

``SensorReadings`` is what ``BrakeCorner.sensors()`` returns (SI units):

* ``clamp_force_n``: the inner-pad force (eqs 13-15), N, >= 0 (a force sensor in the
  caliper load path);
* ``motor_speed_rad_s``: rotor (sun) speed, rad/s (resolver / Hall speed);
* ``motor_current_a``: motor current, A (shunt);
* ``motor_angle_rad``: rotor angle, rad, from the released rest position (resolver,
  unwrapped);
* ``spindle_position_m``: spindle position, m, + toward the disc (derived from the
  rotor angle on a real EMB; here the model's z_s).

Default: ``IdealSensors`` (exact model values). ``NoisySensors`` adds seeded white
Gaussian noise with a fixed standard deviation per channel (the RNG is seeded, so runs
stay reproducible); clamp force stays >= 0. No filtering, delay or quantisation here:
quantisation to CAN LSBs belongs to the COM layer (firmware_model/scaling.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from plant.model import I_I, I_TH_S, I_W_S, I_Z_S, clamp_force_n


@dataclass(frozen=True)
class SensorReadings:
    """One sample of the corner's sensors (SI units, see module docstring)."""

    clamp_force_n: float
    motor_speed_rad_s: float
    motor_current_a: float
    motor_angle_rad: float
    spindle_position_m: float


def ideal_readings(state: np.ndarray, packed_params: np.ndarray) -> SensorReadings:
    """Exact readings of model state ``state`` (``packed_params`` from pack_params)."""
    x = state.tolist()   # one conversion to Python floats (this runs every 1 ms)
    return SensorReadings(
        clamp_force_n=float(clamp_force_n(state, packed_params)),
        motor_speed_rad_s=x[I_W_S],
        motor_current_a=x[I_I],
        motor_angle_rad=x[I_TH_S],
        spindle_position_m=x[I_Z_S],
    )


class IdealSensors:
    """Exact model values (the default)."""

    def read(self, state: np.ndarray, packed_params: np.ndarray) -> SensorReadings:
        return ideal_readings(state, packed_params)

    def reset(self) -> None:
        """Nothing to reset."""


@dataclass(frozen=True)
class SensorNoise:
    """Standard deviation of white Gaussian noise per channel (SI units, >= 0)."""

    clamp_force_n: float = 0.0
    motor_speed_rad_s: float = 0.0
    motor_current_a: float = 0.0
    motor_angle_rad: float = 0.0
    spindle_position_m: float = 0.0


class NoisySensors:
    """Ideal readings plus seeded Gaussian noise; clamp force clipped at 0 N."""

    def __init__(self, noise: SensorNoise, seed: int = 0) -> None:
        for name, value in vars(noise).items():
            if not (value >= 0.0 and np.isfinite(value)):
                raise ValueError(f"SensorNoise.{name}: must be finite and >= 0, got {value!r}")
        self._noise = noise
        self._seed = seed
        self._rng = np.random.default_rng(seed)

    def reset(self) -> None:
        """Restart the noise sequence (same seed: same sequence)."""
        self._rng = np.random.default_rng(self._seed)

    def read(self, state: np.ndarray, packed_params: np.ndarray) -> SensorReadings:
        ideal = ideal_readings(state, packed_params)
        n = self._noise
        e = self._rng.standard_normal(5)
        return SensorReadings(
            clamp_force_n=max(0.0, ideal.clamp_force_n + n.clamp_force_n * e[0]),
            motor_speed_rad_s=ideal.motor_speed_rad_s + n.motor_speed_rad_s * e[1],
            motor_current_a=ideal.motor_current_a + n.motor_current_a * e[2],
            motor_angle_rad=ideal.motor_angle_rad + n.motor_angle_rad * e[3],
            spindle_position_m=ideal.spindle_position_m + n.spindle_position_m * e[4],
        )
