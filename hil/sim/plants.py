"""Named plant variants: the brake corner perturbed within realistic tolerances.

A variant is a frozen description applied to a base parameter set (the packaged
default, or ``--params``): scale factors on parameter keys, a supply voltage, clamp-force
sensor noise, or a pad stiffness that drifts during the run. ``emb-hil sim --plant NAME``
and ``emb-hil compare --plants A,B`` select them by name; a hard case is a scenario
(hil.scenarios) and a variant named together, e.g. ``--scenario hold --plant hot-pad``.

==============  ========================================================================
name            plant
==============  ========================================================================
nominal         the base set as it is
stiffness-30    clamp stiffness -30 %: pad_n_per_m and caliper_n_per_m x 0.7 (pads and
                caliper spread most; the steel gear and screw stiffnesses stay)
stiffness+30    clamp stiffness +30 % (x 1.3)
friction-x0.5   every [friction] key x 0.5 (static moments, load coefficients, pin)
friction-x2     every [friction] key x 2 (screw still back-drivable: M_n1 = 6e-5 m
                per N against the lead p / 2 pi = 1.6e-4 m)
gap-50          pad_gap_m x 0.5 (0.185 mm)
gap+50          pad_gap_m x 1.5 (0.555 mm)
supply-12v      the H-bridge supply is 12 V: the applied voltage is clipped to +-12 V
                (BrakeCorner.supply_v); the controller still commands up to its range
noise-50n       white Gaussian noise of 50 N rms on the clamp-force sensor (seed 0,
                reproducible; plant.sensors.NoisySensors); the metrics use the true force
hot-pad         pad_n_per_m falls linearly by 20 % from 0.3 s to 1.3 s (then stays), in
                10 ms steps (BrakeCorner.set_params); meant for the ``hold`` scenario
==============  ========================================================================

Each variant's set passes plant.physics.check_physics (the corner checks it); the drift
is checked at every step of its schedule.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, fields

import numpy as np

from firmware_model.errors import InputError
from hil.scenarios import Scenario
from hil.sim.closed_loop import ClosedLoopResult, CycleController, run_closed_loop
from plant.corner import BrakeCorner
from plant.params import PlantParams
from plant.physics import check_physics
from plant.sensors import NoisySensors, SensorNoise, SensorReadings

NOMINAL = "nominal"


@dataclass(frozen=True)
class PadDrift:
    """pad_n_per_m x f(t): f = 1 before ``start_s``, then falls linearly to ``end_factor``
    over ``duration_s`` (s) and stays; piecewise constant on a ``update_s`` grid (s)
    from ``start_s`` (each step is one BrakeCorner.set_params, physics-checked)."""

    start_s: float
    duration_s: float
    end_factor: float
    update_s: float = 0.010

    def factor(self, t_s: float) -> float:
        """The stiffness factor in force at time ``t_s`` (s), dimensionless."""
        if t_s < self.start_s:
            return 1.0
        steps_total = max(1, round(self.duration_s / self.update_s))
        step = min(steps_total, math.floor((t_s - self.start_s) / self.update_s + 1e-9) + 1)
        return 1.0 + (self.end_factor - 1.0) * step / steps_total


@dataclass(frozen=True)
class PlantVariant:
    """One named plant: ``scale`` = (parameter key, factor) pairs applied to the base set,
    ``supply_v`` the supply (V, None: unlimited), ``clamp_noise_n`` the clamp-force noise
    (N rms, seeded with ``noise_seed``), ``drift`` a pad-stiffness drift (None: none)."""

    name: str
    description: str
    scale: tuple[tuple[str, float], ...] = ()
    supply_v: float | None = None
    clamp_noise_n: float = 0.0
    noise_seed: int = 0
    drift: PadDrift | None = None

    def params(self, base: PlantParams) -> PlantParams:
        """The base set with this variant's scale factors (validated like a file)."""
        return base.replace(**{key: getattr(base, key) * factor for key, factor in self.scale})

    def check(self, base: PlantParams) -> None:
        """InputError (one line) unless this variant of ``base`` passes the physics check,
        at the start and, with a drift, at its end."""
        params = self.params(base)
        check_physics(params, f"plant {self.name}")
        if self.drift is not None:
            check_physics(params.replace(pad_n_per_m=params.pad_n_per_m * self.drift.end_factor),
                          f"plant {self.name} (end of the drift)")

    def voltage_limit_v(self, controller_limit_v: float) -> float:
        """What reaches the motor at most: the controller's limit or the supply (V)."""
        return controller_limit_v if self.supply_v is None else min(controller_limit_v,
                                                                       self.supply_v)

    def corner(self, base: PlantParams) -> VariantCorner:
        """A fresh corner of this variant on ``base``."""
        sensors = None
        if self.clamp_noise_n > 0.0:
            sensors = NoisySensors(SensorNoise(clamp_force_n=self.clamp_noise_n), self.noise_seed)
        return VariantCorner(self.params(base), sensors=sensors, supply_v=self.supply_v,
                             drift=self.drift)


class VariantCorner(BrakeCorner):
    """A BrakeCorner that applies a pad drift by its own clock and records the true
    clamp force at every ``sensors()`` call (``true_force_n``: the model's force, N,
    without the sensor noise), so the metrics of a noisy run use the real force."""

    def __init__(self, params: PlantParams, *, sensors: object | None = None,
                 supply_v: float | None = None, drift: PadDrift | None = None) -> None:
        self._base = params
        self._drift = drift
        self._factor = 1.0
        self.true_force_n: list[float] = []
        super().__init__(params, sensors=sensors, supply_v=supply_v)

    def reset(self, state: np.ndarray | None = None) -> None:
        super().reset(state)
        self.true_force_n = []
        if self._factor != 1.0:
            self._factor = 1.0
            self.set_params(self._base)

    def advance(self, voltage_v: float, duration_s: float) -> None:
        if self._drift is not None:
            factor = self._drift.factor(self.time_s)
            if factor != self._factor:
                self._factor = factor
                self.set_params(self._base.replace(pad_n_per_m=self._base.pad_n_per_m * factor))
        super().advance(voltage_v, duration_s)

    def sensors(self) -> SensorReadings:
        self.true_force_n.append(self.clamp_force_n)
        return super().sensors()


def _scaled_section(section: str, factor: float) -> tuple[tuple[str, float], ...]:
    """(key, factor) for every key of a parameter-file section."""
    return tuple((f.name, factor) for f in fields(PlantParams) if f.metadata["section"] == section)


_CLAMP_STIFFNESS = ("pad_n_per_m", "caliper_n_per_m")


def _registry(*variants: PlantVariant) -> dict[str, PlantVariant]:
    return {v.name: v for v in variants}


PLANT_VARIANTS: dict[str, PlantVariant] = _registry(
    PlantVariant(NOMINAL, "the base parameter set"),
    PlantVariant("stiffness-30", "pad and caliper stiffness -30 %",
                 tuple((k, 0.7) for k in _CLAMP_STIFFNESS)),
    PlantVariant("stiffness+30", "pad and caliper stiffness +30 %",
                 tuple((k, 1.3) for k in _CLAMP_STIFFNESS)),
    PlantVariant("friction-x0.5", "every friction term x 0.5", _scaled_section("friction", 0.5)),
    PlantVariant("friction-x2", "every friction term x 2", _scaled_section("friction", 2.0)),
    PlantVariant("gap-50", "pad gap -50 % (0.185 mm)", (("pad_gap_m", 0.5),)),
    PlantVariant("gap+50", "pad gap +50 % (0.555 mm)", (("pad_gap_m", 1.5),)),
    PlantVariant("supply-12v", "12 V supply: applied voltage clipped to +-12 V", supply_v=12.0),
    PlantVariant("noise-50n", "50 N rms clamp-force sensor noise (seed 0)", clamp_noise_n=50.0),
    PlantVariant("hot-pad", "pad stiffness -20 % from 0.3 s to 1.3 s (hot brake)",
                 drift=PadDrift(start_s=0.3, duration_s=1.0, end_factor=0.8)),
)


def get_variant(name: str) -> PlantVariant:
    """The variant called ``name`` (InputError naming the known ones otherwise)."""
    try:
        return PLANT_VARIANTS[name]
    except KeyError:
        raise InputError(f"plant {name!r} is unknown (known: {', '.join(PLANT_VARIANTS)})") from None


def run_on_plant(scenario: Scenario, controller: CycleController, variant: PlantVariant,
                 base: PlantParams, *, rate_hz: int, controller_name: str = "",
                 progress: Callable[[int, int], None] | None = None) -> ClosedLoopResult:
    """``run_closed_loop`` on a fresh corner of ``variant``; the result's clamp force is
    the true one (the controller saw the sensor's, noise included)."""
    corner = variant.corner(base)
    result = run_closed_loop(scenario, controller, corner, rate_hz=rate_hz,
                             controller_name=controller_name, progress=progress)
    true_force = np.array(corner.true_force_n)
    if true_force.shape != result.clamp_force_n.shape:  # run_closed_loop reads once per sample
        raise RuntimeError(f"{len(true_force)} sensor reads for {len(result.clamp_force_n)} samples")
    return dataclasses.replace(result, clamp_force_n=true_force)
