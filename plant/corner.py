"""One EMB brake corner: the model, its integrator and its sensors behind one object.

This is how the ECU loop and the brake-corner process drive the plant: every
controller period (1 ms) ``advance(voltage_v, 1e-3)`` integrates the model with the
voltage held, then ``sensors()`` gives the readings for the next frames.

``advance`` owns the invariants: the voltage must be finite, the duration finite and
>= 0; the duration is split into whole RK4 steps of ``dt_s`` (plus one shorter step
for a remainder that is not a multiple of ``dt_s``); the whole inner loop runs in one
compiled call (plant.integrator.advance); a non-finite state (a user step far beyond
the stability limit) raises FloatingPointError instead of returning garbage.

Two properties of a real corner that the controller does not set:

* ``supply_v``: the H-bridge cannot apply more than the supply, so ``advance`` clips
  the commanded voltage to [-supply_v, +supply_v] (V; None: no limit, the voltage as
  commanded, which the ECU's signal range keeps within 24 V);
* ``set_params``: the parameter set may change between two ``advance`` calls (a pad
  that softens as it heats); the state, the time and the sensor model stay, the new set
  must pass the physics check at the corner's own RK4 step.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from firmware_model.errors import InputError
from plant.integrator import advance as _advance
from plant.integrator import check_step, choose_step_s, split_duration
from plant.model import N_STATES, clamp_force_n, pack_params, rest_state
from plant.params import PlantParams, load_params
from plant.physics import check_physics
from plant.sensors import IdealSensors, SensorReadings


@functools.lru_cache(maxsize=16)
def default_step_s(params: PlantParams) -> float:
    """The RK4 step derived from the model's fastest mode (plant.integrator)."""
    return choose_step_s(params)


class BrakeCorner:
    """The brake corner plant.

    Args:
        params: the parameter set (``load_params()`` when None).
        dt_s: RK4 step in s; None = derived from the fastest linearised mode
            (``plant.integrator.choose_step_s``: 1/64 ms for the default set).
        sensors: a sensor model with ``read(state, packed_params)`` and ``reset()``;
            ideal when None.
        supply_v: the supply voltage, V (> 0): ``advance`` clips the commanded voltage
            to +- this; None = no limit.
    """

    def __init__(self, params: PlantParams | None = None, dt_s: float | None = None,
                 sensors: object | None = None, supply_v: float | None = None) -> None:
        self.params = params if params is not None else load_params()
        check_physics(self.params, "plant parameters")  # a set RK4 can run at 1 ms
        if dt_s is None:
            dt_s = default_step_s(self.params)
        if not (isinstance(dt_s, (int, float)) and math.isfinite(dt_s) and dt_s > 0):
            raise InputError(f"BrakeCorner: dt_s must be a finite step > 0 s, got {dt_s!r}")
        self.dt_s = float(dt_s)
        if supply_v is not None and not (isinstance(supply_v, (int, float))
                                         and not isinstance(supply_v, bool)
                                         and math.isfinite(supply_v) and supply_v > 0):
            raise InputError(f"BrakeCorner: supply_v must be a finite voltage > 0 V, got {supply_v!r}")
        self.supply_v = None if supply_v is None else float(supply_v)
        self._packed = pack_params(self.params)
        self._sensors = sensors if sensors is not None else IdealSensors()
        self._x = rest_state()
        self._steps = 0
        self._extra_s = 0.0
        self._last_duration_s = -1.0
        self._last_split = (0, 0.0)
        self.reset()

    def reset(self, state: np.ndarray | None = None) -> None:
        """Back to t = 0 in ``state`` (the released rest state when None)."""
        if state is None:
            self._x = rest_state()
        else:
            x = np.array(state, dtype=np.float64)
            if x.shape != (N_STATES,) or not np.all(np.isfinite(x)):
                raise InputError(f"BrakeCorner.reset: state must be {N_STATES} finite values")
            self._x = x
        self._steps = 0
        self._extra_s = 0.0
        self._sensors.reset()

    @property
    def time_s(self) -> float:
        """Simulated time since reset, s."""
        return self._steps * self.dt_s + self._extra_s

    @property
    def state(self) -> np.ndarray:
        """A copy of the model state (layout: plant.model docstring)."""
        return self._x.copy()

    @property
    def packed_params(self) -> np.ndarray:
        """The parameter vector the compiled model reads (a copy)."""
        return self._packed.copy()

    def advance(self, voltage_v: float, duration_s: float) -> None:
        """Integrate over ``duration_s`` (s, >= 0) with ``voltage_v`` (V) held."""
        if not math.isfinite(voltage_v):
            raise InputError(f"BrakeCorner.advance: voltage must be finite, got {voltage_v!r}")
        if not (math.isfinite(duration_s) and duration_s >= 0.0):
            raise InputError(f"BrakeCorner.advance: duration must be finite and >= 0 s, "
                             f"got {duration_s!r}")
        if self.supply_v is not None:
            voltage_v = min(self.supply_v, max(-self.supply_v, voltage_v))
        if duration_s == self._last_duration_s:         # the 1 ms case: no re-split
            n_steps, last_dt = self._last_split
        else:
            n_steps, last_dt = split_duration(duration_s, self.dt_s)
            self._last_duration_s, self._last_split = duration_s, (n_steps, last_dt)
        finite = _advance(self._x, float(voltage_v), n_steps, self.dt_s, last_dt, self._packed)
        self._steps += n_steps
        self._extra_s += last_dt
        if not finite:
            raise FloatingPointError(
                f"BrakeCorner: state diverged at t = {self.time_s:.6f} s (dt_s = {self.dt_s} s "
                "beyond the RK4 stability limit? see plant.integrator.choose_step_s)")

    def set_params(self, params: PlantParams) -> None:
        """Use ``params`` from the next ``advance`` on (state, time and sensors kept).

        InputError when the set fails the physics check (plant.physics.check_physics)
        or needs more RK4 steps per 1 ms period than this corner's step ``dt_s`` makes
        (the step is fixed at construction: a set with a faster mode than the first
        one would integrate unstably)."""
        if not isinstance(params, PlantParams):
            raise InputError(f"BrakeCorner.set_params: a PlantParams is needed, got {type(params).__name__}")
        needed = check_step(params).steps  # what check_physics checks, computed once
        made = math.floor(1e-3 / self.dt_s * (1.0 + 1e-12))
        if needed > made:
            check_physics(params, "BrakeCorner.set_params")  # names the key when it fails
            raise InputError(f"BrakeCorner.set_params: the set needs {needed:g} RK4 steps per "
                             f"1 ms, the corner's step dt_s = {self.dt_s:g} s makes {made}")
        self.params = params
        self._packed = pack_params(params)

    @property
    def clamp_force_n(self) -> float:
        """The model's clamp force now (N), without the sensor model (its noise)."""
        return float(clamp_force_n(self._x, self._packed))

    def sensors(self) -> SensorReadings:
        """The sensor readings for the current state."""
        return self._sensors.read(self._x, self._packed)
