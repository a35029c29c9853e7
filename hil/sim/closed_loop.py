"""The closed loop in one process: scenario -> VCU request -> controller -> plant.

This loop is the reference the multi-process HIL run must reproduce bit for bit. It
follows the cycle semantics of docs/architecture.md exactly; cycle k covers simulated
time [k T, (k+1) T) with T = 1 / rate_hz (1 ms by default):

1. the corner's sensors are read at t = k T; the clamp force is quantised as the corner
   COM packs CORNER_ClampForce (``measured_force_raw``: 1 N, half away from zero,
   saturated to the signal's valid range 0..50 000 N);
2. when k % (10 ms / T) == 0 the VCU samples the scenario's command at t = k T
   (``cycle_time_s(k)`` = k * T with T = 1.0 / rate_hz, the same product the VCU node
   computes) and rounds it to the VCU_BrakeRequest signal
   (``CLAMP_FORCE.physical_to_raw``); between updates the last request holds;
3. the per-cycle controller runs on those raw inputs and returns the voltage raw
   (int16, 0.01 V);
4. the corner applies ``VOLTAGE.to_physical(voltage_raw)`` held over [k T, (k+1) T).

The per-cycle controller is pluggable: any object with ``cycle(CycleInputs) -> int``
(:class:`CycleController`). :class:`ForceErrorCycle` adapts a raw controller
(``step(force_error_raw) -> voltage_raw``, e.g. the fuzzy controllers) to it; the full
ECU task (COM + E2E + state machine) plugs in through its own adapter that packs the
cycle's frames from the same inputs.
"""

from __future__ import annotations

import functools

import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np

from firmware_model.controllers import DEFAULT_CONTROLLER, ECU_CONTROLLERS, make_ecu_controller
from firmware_model.ecu import RawController, controller_step
from firmware_model.errors import InputError
from firmware_model.fixedpoint import INT32_MAX, INT32_MIN, saturate
from firmware_model.fuzzy_design import load_design
from firmware_model.fuzzy_fixed import FixedFuzzyController
from firmware_model.fuzzy_float import FloatFuzzyController
from firmware_model.fuzzy_pi import FixedFuzzyPiController
from firmware_model.fuzzy_pi_float import FloatFuzzyPiController
from firmware_model.fuzzy_rate import FixedFuzzyRateController, FloatFuzzyRateController
from firmware_model.pi_control import FixedPiController, FloatPiController
from firmware_model.scaling import CLAMP_FORCE, VOLTAGE
from hil.scenarios import Scenario
from plant.corner import BrakeCorner
from plant.sensors import SensorReadings

DEFAULT_RATE_HZ = 1000
VCU_PERIOD_S = 0.010


@dataclass(frozen=True)
class CycleInputs:
    """What the ECU has received for cycle ``k`` (raw signals, as on the bus).

    ``request_raw`` is the latest VCU_BrakeRequest (uint16, 1 N); ``request_updated``
    is True on the cycles where the VCU sent it (k % vcu_every == 0). ``measured_force_raw``
    is CORNER_ClampForce for t = k T (uint16, 1 N). ``sensors`` are the corner's physical
    readings at t = k T, from which a full-ECU adapter packs CORNER_MotorState.
    """

    k: int
    request_raw: int
    request_updated: bool
    measured_force_raw: int
    sensors: SensorReadings


class CycleController(Protocol):
    """One ECU task cycle: the cycle's inputs -> voltage raw (int16, 0.01 V)."""

    def cycle(self, inputs: CycleInputs) -> int: ...


class ForceErrorCycle:
    """Adapter: error = request raw - measured raw (int32), voltage = controller.step(error)
    (``step(error, request raw)`` for a controller with ``takes_request``, as the ECU task
    calls it: :func:`firmware_model.ecu.controller_step`)."""

    def __init__(self, controller: RawController) -> None:
        self.controller = controller

    def cycle(self, inputs: CycleInputs) -> int:
        error = saturate(inputs.request_raw - inputs.measured_force_raw, INT32_MIN, INT32_MAX)
        return controller_step(self.controller, error, inputs.request_raw)


def _full_ecu(params_path: str | None = None, impl: str = "python",
              controller: str = DEFAULT_CONTROLLER) -> CycleController:
    """The full ECU task of implementation ``impl`` (firmware_model.ecu_impl) with the ECU
    controller ``controller`` (firmware_model.controllers) behind the corner COM and the
    VCU packer; InputError when ``impl`` cannot run here."""
    from firmware_model.ecu_impl import ecu_impl_unavailable, make_ecu_task
    from plant.calibration import table_for_params
    from hil.sim.loop_adapter import FullEcuCycle  # the HIL's own COM/ECU stack

    reason = ecu_impl_unavailable(impl)
    if reason is not None:
        raise InputError(f"--controller {'ecu-c' if impl == 'c' else 'ecu'}: {reason}")
    return FullEcuCycle(make_ecu_task(impl, make_ecu_controller(controller),
                                      stiffness=table_for_params(params_path)))


#: Per-cycle controllers selectable by name (``emb-hil sim --controller``): for each law
#: of the family its float reference (``-float``) and its integer ECU implementation
#: (``-fixed``): the paper's fuzzy map (``fuzzy-``, firmware_model.fuzzy_fixed), the PI
#: with clamping anti-windup (``pi-``, firmware_model.pi_control) and the fuzzy map on
#: the predicted error plus a band-limited integral (``fuzzy-rate-``,
#: firmware_model.fuzzy_rate), the two-input fuzzy PI on the error and its integral
#: (``fuzzy-pi-``, firmware_model.fuzzy_pi); and the full ECU task (corner COM, VCU
#: packer, E2E, state machine and the integer controller: hil.sim.loop_adapter), as the
#: Python model with the ECU's default controller (``ecu``) or a named one (``ecu-NAME``
#: for every name of firmware_model.controllers) or as the C firmware with the default
#: (``ecu-c``, firmware_model.ecu_c).
#: Each factory takes the plant parameter file of the run (None: the packaged one):
#: the full ECU calibrates its stiffness check to it, the bare controllers ignore it.
CONTROLLERS: dict[str, Callable[[str | None], CycleController]] = {
    "fuzzy-float": lambda _params: ForceErrorCycle(FloatFuzzyController(load_design())),
    "fuzzy-fixed": lambda _params: ForceErrorCycle(FixedFuzzyController.load()),
    "pi-float": lambda _params: ForceErrorCycle(FloatPiController()),
    "pi-fixed": lambda _params: ForceErrorCycle(FixedPiController()),
    "fuzzy-rate-float": lambda _params: ForceErrorCycle(FloatFuzzyRateController()),
    "fuzzy-rate-fixed": lambda _params: ForceErrorCycle(FixedFuzzyRateController()),
    "fuzzy-pi-float": lambda _params: ForceErrorCycle(FloatFuzzyPiController()),
    "fuzzy-pi-fixed": lambda _params: ForceErrorCycle(FixedFuzzyPiController.load()),
    "ecu": _full_ecu,
    **{f"ecu-{name}": functools.partial(_full_ecu, controller=name) for name in ECU_CONTROLLERS},
    "ecu-c": lambda params: _full_ecu(params, "c"),
}

#: the ECU's default controller as a bare integer controller (``emb-hil sim``'s default)
DEFAULT_SIM_CONTROLLER = f"{DEFAULT_CONTROLLER}-fixed"


def make_controller(name: str, params_path: str | None = None) -> CycleController:
    """A fresh per-cycle controller registered as ``name`` (InputError if unknown)."""
    try:
        factory = CONTROLLERS[name]
    except KeyError:
        raise InputError(f"controller {name!r} is unknown (known: {', '.join(CONTROLLERS)})") from None
    return factory(params_path)


def cycle_time_s(k: int, rate_hz: int = DEFAULT_RATE_HZ) -> float:
    """Start of cycle ``k`` in simulated seconds: k * T, T = 1.0 / rate_hz (1e-3 s)."""
    return k * (1.0 / rate_hz)


def measured_force_raw(clamp_force_n: float) -> int:
    """CORNER_ClampForce raw of a force: 1 N, half away from zero, valid range 0..50 000."""
    return saturate(CLAMP_FORCE.physical_to_raw(clamp_force_n), CLAMP_FORCE.valid_min,
                    CLAMP_FORCE.valid_max)


def vcu_every_cycles(rate_hz: int) -> int:
    """Cycles per VCU request period (10 ms); InputError when not a whole number."""
    if isinstance(rate_hz, bool) or not isinstance(rate_hz, int) or not 100 <= rate_hz <= 20_000:
        raise InputError(f"--rate-hz {rate_hz!r}: must be an integer in 100..20000 Hz")
    if rate_hz % 100:
        raise InputError(f"--rate-hz {rate_hz}: the 10 ms VCU period must be a whole "
                         "number of controller cycles (use a multiple of 100 Hz)")
    return rate_hz // 100


@dataclass(frozen=True)
class ClosedLoopResult:
    """A recorded run. Plant samples at t_s[k] = k T for k = 0..n (n + 1 samples);
    the controller outputs of cycles 0..n-1 (n values, held over [k T, (k+1) T))."""

    scenario: str
    controller: str
    rate_hz: int
    t_s: np.ndarray
    command_n: np.ndarray  # the scenario's command at k T (continuous, not sampled)
    request_raw: np.ndarray  # the VCU request the ECU held in cycle k (n values)
    measured_force_raw: np.ndarray  # CORNER_ClampForce signal at k T (n + 1 values)
    clamp_force_n: np.ndarray  # true clamp force at k T
    spindle_position_m: np.ndarray
    motor_speed_rad_s: np.ndarray
    motor_current_a: np.ndarray
    voltage_raw: np.ndarray  # n values

    @property
    def voltage_v(self) -> np.ndarray:
        return self.voltage_raw * VOLTAGE.lsb

    @property
    def force_error_raw(self) -> np.ndarray:
        """The controller input of cycles 0..n-1 (request raw - measured raw)."""
        return self.request_raw - self.measured_force_raw[:-1]


def run_closed_loop(
    scenario: Scenario,
    controller: CycleController,
    corner: BrakeCorner | None = None,
    *,
    rate_hz: int = DEFAULT_RATE_HZ,
    controller_name: str = "",
    progress: Callable[[int, int], None] | None = None,
) -> ClosedLoopResult:
    """Run ``scenario`` for its duration with ``controller`` on ``corner`` (reset first)."""
    vcu_every = vcu_every_cycles(rate_hz)
    period_s = 1.0 / rate_hz
    n = int(round(scenario.duration_s * rate_hz))
    corner = corner if corner is not None else BrakeCorner()
    corner.reset()
    t_s = np.arange(n + 1) * period_s
    command = np.empty(n + 1)
    request = np.empty(n, dtype=np.int64)
    measured = np.empty(n + 1, dtype=np.int64)
    force = np.empty(n + 1)
    spindle = np.empty(n + 1)
    speed = np.empty(n + 1)
    current = np.empty(n + 1)
    voltage = np.empty(n, dtype=np.int64)
    request_raw = 0
    progress_every = max(1, n // 10)
    for k in range(n + 1):
        s = corner.sensors()
        command[k] = scenario.request_n(cycle_time_s(k, rate_hz))
        measured_raw = measured_force_raw(s.clamp_force_n)
        measured[k] = measured_raw
        force[k] = s.clamp_force_n
        spindle[k] = s.spindle_position_m
        speed[k] = s.motor_speed_rad_s
        current[k] = s.motor_current_a
        if k == n:
            break
        updated = k % vcu_every == 0
        if updated:
            request_raw = CLAMP_FORCE.physical_to_raw(command[k])
        request[k] = request_raw
        v_raw = controller.cycle(CycleInputs(k, request_raw, updated, measured_raw, s))
        if type(v_raw) is not int or not VOLTAGE.raw_min <= v_raw <= VOLTAGE.raw_max:
            raise TypeError(f"cycle {k}: the controller returned {v_raw!r}, not an int16 voltage raw")
        voltage[k] = v_raw
        corner.advance(VOLTAGE.to_physical(v_raw), period_s)
        if progress is not None and (k + 1) % progress_every == 0:
            progress(k + 1, n)
    return ClosedLoopResult(scenario.name, controller_name, rate_hz, t_s, command, request,
                            measured, force, spindle, speed, current, voltage)


def write_trajectory_json(result: ClosedLoopResult, metrics: dict, path: str | Path) -> None:
    """Metrics plus the run's trajectory (lists) as one JSON document."""
    doc = {
        "scenario": result.scenario,
        "controller": result.controller,
        "rate_hz": result.rate_hz,
        "metrics": metrics,
        **metrics,
        "trajectory": {
            "t_s": result.t_s.tolist(),
            "command_n": result.command_n.tolist(),
            "clamp_force_n": result.clamp_force_n.tolist(),
            "measured_force_raw": result.measured_force_raw.tolist(),
            "request_raw": result.request_raw.tolist(),
            "voltage_raw": result.voltage_raw.tolist(),
            "spindle_position_m": result.spindle_position_m.tolist(),
            "motor_speed_rad_s": result.motor_speed_rad_s.tolist(),
            "motor_current_a": result.motor_current_a.tolist(),
        },
    }
    Path(path).write_text(json.dumps(doc, allow_nan=False) + "\n", encoding="utf-8")
