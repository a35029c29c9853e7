"""Clamp-force gradient plausibility: the pure check and its bound derived from the plant."""

from __future__ import annotations

import ast
import inspect

import numpy as np
import pytest

import firmware_model.plausibility as plausibility_module
from firmware_model.ecu_config import EcuConfig
from firmware_model.plausibility import FORCE_SPAN_RAW, force_gradient_plausible
from plant.corner import BrakeCorner
from plant.params import load_params

STEP = EcuConfig().force_gradient_max_n_per_cycle


@pytest.mark.parametrize("elapsed", [1, 2, 7])
def test_bound_is_step_times_cycles_since_the_reference(elapsed: int) -> None:
    ref = 20_000
    for sign in (1, -1):
        assert force_gradient_plausible(ref, ref + sign * STEP * elapsed, elapsed, STEP)
        assert not force_gradient_plausible(ref, ref + sign * (STEP * elapsed + 1), elapsed, STEP)


def test_after_enough_cycles_every_value_of_the_range_passes() -> None:
    cap = FORCE_SPAN_RAW // STEP + 1
    assert not force_gradient_plausible(0, FORCE_SPAN_RAW, cap - 2, STEP)
    for elapsed in (cap, cap + 1, 10**6):
        assert force_gradient_plausible(0, FORCE_SPAN_RAW, elapsed, STEP)
        assert force_gradient_plausible(FORCE_SPAN_RAW, 0, elapsed, STEP)


def test_check_is_integer_only() -> None:
    tree = ast.parse(inspect.getsource(plausibility_module))
    assert not [n for n in ast.walk(tree) if isinstance(n, ast.Constant) and isinstance(n.value, float)]
    assert not [n for n in ast.walk(tree) if isinstance(n, ast.BinOp) and isinstance(n.op, ast.Div)]


def _max_sampled_step_n(voltage_v, duration_s: float) -> int:  # noqa: ANN001
    """Largest |dF| between consecutive 1 ms samples (rounded to the 1 N LSB)."""
    corner = BrakeCorner(load_params())
    corner.reset()
    forces = []
    for k in range(round(duration_s * 1000)):
        forces.append(round(corner.sensors().clamp_force_n))
        corner.advance(voltage_v(k * 1e-3), 1e-3)
    return int(np.max(np.abs(np.diff(forces))))


def test_bound_covers_the_plant_at_the_voltage_limits_with_the_jitter_factor() -> None:
    """Derivation of EcuConfig.force_gradient_max_n_per_cycle (see ecu_config.py):
    +-24 V bang-bang from the air gap to ~49 kN and back, the Fig. 4 profile at 24 V,
    and a square wave at contact. Two accepted samples one cycle apart can be two
    sample periods apart in realtime, so the bound must cover twice the largest step."""
    runs = {
        "apply 1 s at +24 V, release at -24 V": _max_sampled_step_n(lambda t: 24.0 if t < 1.0 else -24.0, 1.3),
        "Fig. 4 profile at 24 V": _max_sampled_step_n(
            lambda t: 24.0 if t < 0.2 else (-24.0 if t < 0.4 else 0.0), 0.6),
        "square +-24 V at contact": _max_sampled_step_n(
            lambda t: 24.0 if t < 0.15 or int((t - 0.15) / 0.05) % 2 else -24.0, 0.6),
    }
    worst = max(runs.values())
    assert 300 < worst  # the runs really move the brake at full speed (measured 521 N)
    assert 2 * worst <= STEP, runs
    # and the bound is not vacuous: a random value is rejected most of the time
    assert 2 * STEP < FORCE_SPAN_RAW // 10
