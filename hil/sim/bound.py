"""The IAE lower bound of a scenario: the plant's full-voltage response, ideal holding.

No controller can make the clamp force rise or fall faster than the plant does at the
largest voltage it may apply; :func:`iae_bound` turns that into a number to compare a
controller's IAE with (``emb-hil compare`` reports IAE / bound).

The bound trajectory
--------------------
The real plant (plant.corner.BrakeCorner, its own RK4 step ``dt_s``: 1 ms / 64 for the
default set) is driven by an ideal relay evaluated at every RK4 step, on the scenario's
continuous command r(t) (not the 10 ms VCU samples, so the bound also holds for a
controller that predicts the request) and on the plant's true clamp force F:

    V = +Vmax if s > 0, -Vmax if s < 0, 0 if s = 0;   s = (r - F) + tau (dr/dt - dF/dt)

with ``tau = HOLD_SLIDING_TIME_S`` and the rates taken as differences over one RK4
step. Far from the command (|r - F| >> tau |dF/dt|) this is the full-voltage response:
+Vmax while the command is above the force, -Vmax below. Within about tau |dF/dt|
(600 N at 200 kN/s) of the command the tau term switches to braking, so the force
arrives without the momentum overshoot of a pure relay (that would ring at about
+-360 N around the command) and then holds it: measured on the default set, within 5 N
from 30 ms after the arrival at a constant 10 kN, 6.4 N on the 2 Hz sine of ``sine`` and
28 N on the 8 Hz one of ``abs-8hz``.

The error the bound counts
--------------------------
Each sample k of the metrics' grid (t_k = k T, T = 1 ms; hil.sim.metrics.iae_n_s, the
rectangle rule on the same continuous command r_k) is *held* or *free*:

* held: the force is taken to be exactly at the command, error 0 (assumption: a
  controller can hold a force it has reached). The run starts held (r = 0, F = 0).
* held -> free ("departure") when the command moves away faster than the plant can
  follow: |r - F| > ``HOLD_BAND_N`` and r moves away from F (dr/dt has the sign of
  r - F). So a jump of the command departs at once; the overshoot after an arrival,
  while the command stands or moves towards the force, is never counted.
* free: the error is |r_k - F_k| of the simulated plant.
* free -> held ("arrival") when F has crossed r or is within ``HOLD_BAND_N`` of it.

Assumptions (also in ``BoundResult.assumptions``)
-------------------------------------------------
1. |V| <= ``voltage_limit_v`` is the only limit: the paper's +-20 V
   (``PAPER_VOLTAGE_LIMIT_V``: its Fig. 4 test voltage and the largest command of the
   fuzzy law, the centroid of its PB set); no current limit.
2. Ideal switching at every RK4 step (64 kHz), with the plant's true force and its
   exact derivative: no 1 ms sample and hold, no CAN quantisation, no sensor noise,
   no knowledge limited to the 10 ms VCU request.
3. Holding is free (assumption 1 of the error): errors below ``HOLD_BAND_N`` while held
   are not counted, nor the arrival overshoot.
4. Full voltage from the moment the command departs gives the largest (smallest)
   reachable force at every later instant (assumed, not proven for the nonlinear
   model: from voltage to force the plant is a chain of positive gains, current,
   speed, angle, stiffness, so a lower voltage at any instant should not give a larger
   force later; tests/hil/sim/test_bound.py checks that no registered controller
   beats the bound on a step). The braking near arrival (the tau term)
   makes the counted error slightly larger than pure full voltage until the crossing:
   measured on paper-fig7, 993.7 against 993.0 N s (0.06 %;
   tests/hil/sim/test_bound.py checks 0.5 % against that hand computation).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from firmware_model.errors import InputError
from firmware_model.scaling import CLAMP_FORCE
from hil.scenarios import Scenario
from hil.sim.closed_loop import DEFAULT_RATE_HZ, cycle_time_s, vcu_every_cycles
from plant.corner import BrakeCorner
from plant.integrator import split_duration
from plant.params import PlantParams

#: The paper's supply limit (V): its Fig. 4 open-loop test voltage and the fuzzy law's
#: largest command (firmware_model/fuzzy_design.toml: the centroid of PB is 20.0 V).
PAPER_VOLTAGE_LIMIT_V = 20.0
#: Time constant of the relay's sliding surface s = e + tau de/dt (s).
HOLD_SLIDING_TIME_S = 3.0e-3
#: Force band around the command within which the force counts as arrived/held (N).
HOLD_BAND_N = 50.0

ASSUMPTIONS = (
    "Lower bound of the IAE (N s) on the metrics' 1 ms grid against the continuous command: "
    "the real plant driven at |V| <= the voltage limit by an ideal relay switched at every "
    "RK4 step on the true force (full voltage towards the command, braking only within "
    "tau |dF/dt| of it, tau = 3 ms); once the force has reached the command (within 50 N "
    "or crossed) it counts as held exactly (error 0) until the command moves away from the "
    "force by more than 50 N; no sample and hold, no CAN quantisation, no sensor noise, "
    "no current limit, the command known without the 10 ms VCU sampling."
)


@dataclass(frozen=True)
class BoundResult:
    """The bound of one scenario on one plant.

    Arrays on the metrics' grid t_s[k] = k T (n + 1 samples): ``command_n`` the continuous
    command (N), ``plant_force_n`` the simulated plant's clamp force (N), ``bound_force_n``
    the force the bound credits (the command where held, the plant's force where free),
    ``held`` True where the error counts 0. ``iae_bound_n_s`` = sum over k < n of
    |command - bound force| x T (N s). ``arrival_times_s`` / ``departure_times_s``: the
    switch instants (s, at the RK4 step). ``vcu_sampling_iae_n_s``: the IAE (N s) of the
    VCU request itself (10 ms samples, 1 N) against the command, i.e. of a controller
    that follows the request it receives exactly; not part of the bound.
    """

    scenario: str
    voltage_limit_v: float
    iae_bound_n_s: float
    t_s: np.ndarray
    command_n: np.ndarray
    plant_force_n: np.ndarray
    bound_force_n: np.ndarray
    held: np.ndarray
    arrival_times_s: tuple[float, ...]
    departure_times_s: tuple[float, ...]
    vcu_sampling_iae_n_s: float
    assumptions: str = ASSUMPTIONS

    def summary(self) -> dict:
        """The scalars as a JSON-ready dict (no arrays)."""
        return {
            "scenario": self.scenario,
            "voltage_limit_v": self.voltage_limit_v,
            "iae_bound_n_s": self.iae_bound_n_s,
            "arrival_times_s": list(self.arrival_times_s),
            "departure_times_s": list(self.departure_times_s),
            "vcu_sampling_iae_n_s": self.vcu_sampling_iae_n_s,
        }


def _sign(x: float) -> float:
    return 1.0 if x > 0.0 else -1.0 if x < 0.0 else 0.0


def vcu_sampling_iae_n_s(scenario: Scenario, rate_hz: int = DEFAULT_RATE_HZ) -> float:
    """IAE (N s) of the VCU request (the command sampled every 10 ms, rounded to 1 N,
    held) against the continuous command on the 1 ms grid (rectangle rule)."""
    vcu_every = vcu_every_cycles(rate_hz)
    n = int(round(scenario.duration_s * rate_hz))
    total, request = 0.0, 0.0
    for k in range(n):
        command = scenario.request_n(cycle_time_s(k, rate_hz))
        if k % vcu_every == 0:
            request = CLAMP_FORCE.to_physical(CLAMP_FORCE.physical_to_raw(command))
        total += abs(command - request)
    return total / rate_hz


def iae_bound(scenario: Scenario, params: PlantParams | None = None,
              voltage_limit_v: float = PAPER_VOLTAGE_LIMIT_V, *,
              corner: BrakeCorner | None = None, rate_hz: int = DEFAULT_RATE_HZ) -> BoundResult:
    """The bound of ``scenario`` (module docstring) on ``params`` (None: the packaged set).

    ``voltage_limit_v``: the largest |V| (V, > 0). ``corner``: a corner to drive instead
    of ``BrakeCorner(params)`` (a plant variant; it is reset first and read through
    ``clamp_force_n``, so a noisy sensor model does not enter). ``rate_hz``: the metrics'
    grid (the controller rate, Hz). Deterministic: the same inputs give the same result.
    """
    if not (isinstance(voltage_limit_v, (int, float)) and math.isfinite(voltage_limit_v)
            and voltage_limit_v > 0):
        raise InputError(f"iae_bound: voltage_limit_v must be a finite voltage > 0 V, "
                         f"got {voltage_limit_v!r}")
    vcu_every_cycles(rate_hz)
    corner = corner if corner is not None else BrakeCorner(params)
    corner.reset()
    period_s = 1.0 / rate_hz
    sub, rest = split_duration(period_s, corner.dt_s)
    if rest != 0.0:
        raise InputError(f"iae_bound: the corner's step {corner.dt_s:g} s does not divide "
                         f"the {period_s:g} s period")
    dt = corner.dt_s
    n = int(round(scenario.duration_s * rate_hz))
    t_s = np.arange(n + 1) * period_s
    command = np.empty(n + 1)
    force = np.empty(n + 1)
    held_at = np.empty(n + 1, dtype=bool)
    arrivals: list[float] = []
    departures: list[float] = []
    vmax = float(voltage_limit_v)
    held, direction = True, 0.0
    r_prev = scenario.request_n(0.0)
    f_prev = corner.clamp_force_n
    for k in range(n + 1):
        t_k = cycle_time_s(k, rate_hz)
        command[k] = scenario.request_n(t_k)
        force[k] = corner.clamp_force_n
        for j in range(sub if k < n else 1):
            t = t_k + j * dt
            r = command[k] if j == 0 else scenario.request_n(t)
            f = corner.clamp_force_n
            r_rate, f_rate = (r - r_prev) / dt, (f - f_prev) / dt
            e = r - f
            if held and abs(e) > HOLD_BAND_N and e * r_rate > 0.0:
                held, direction = False, _sign(e)
                departures.append(t)
            elif not held and (e * direction <= 0.0 or abs(e) <= HOLD_BAND_N):
                held = True
                arrivals.append(t)
            if j == 0:
                held_at[k] = held  # the sample's mode, after the switch at t_k
            if k == n:
                break
            s = e + HOLD_SLIDING_TIME_S * (r_rate - f_rate)
            corner.advance(vmax * _sign(s), dt)
            r_prev, f_prev = r, f
    bound_force = np.where(held_at, command, force)
    iae = float(np.sum(np.abs(command[:-1] - bound_force[:-1])) * period_s)
    return BoundResult(scenario.name, vmax, iae, t_s, command, force, bound_force, held_at,
                       tuple(arrivals), tuple(departures), vcu_sampling_iae_n_s(scenario, rate_hz))
