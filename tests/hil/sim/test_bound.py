"""The IAE lower bound: a hand check at full voltage, no controller below it, its rules."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from firmware_model.errors import InputError
from hil.scenarios import StepScenario, get_scenario
from hil.sim.bound import HOLD_BAND_N, PAPER_VOLTAGE_LIMIT_V, iae_bound, vcu_sampling_iae_n_s
from hil.sim.closed_loop import CONTROLLERS, make_controller, run_closed_loop
from hil.sim.metrics import iae_n_s
from plant.corner import BrakeCorner

LEVEL_N = 10_000.0
STEP = StepScenario("short-step", "10 kN at 0.01 s", 0.2, 0.01, 0.01, level_n=LEVEL_N)


@pytest.fixture(scope="module")
def bound():
    return iae_bound(STEP)


def _open_loop_full_voltage(voltage_v: float) -> tuple[np.ndarray, np.ndarray]:
    """Clamp force on the 1 ms grid with ``voltage_v`` from the step on (0 before)."""
    corner = BrakeCorner()
    n = int(round(STEP.duration_s * 1000))
    force = np.empty(n + 1)
    for k in range(n + 1):
        force[k] = corner.sensors().clamp_force_n
        if k < n:
            corner.advance(voltage_v if k * 1e-3 >= STEP.start_s - 1e-12 else 0.0, 1e-3)
    return np.arange(n + 1) * 1e-3, force


def test_bound_equals_the_hand_computed_full_voltage_area(bound):
    t, force = _open_loop_full_voltage(PAPER_VOLTAGE_LIMIT_V)
    start = int(round(STEP.start_s * 1000))
    arrived = start + int(np.argmax(force[start:] >= LEVEL_N))
    assert force[arrived] >= LEVEL_N > force[arrived - 1]
    hand = float(np.sum(LEVEL_N - force[start:arrived])) * 1e-3   # error until arrival, then 0
    assert bound.iae_bound_n_s == pytest.approx(hand, rel=5e-3)
    contact = start + int(np.argmax(force[start:] > 0.0))
    dead_time_s = (contact - start) * 1e-3
    assert dead_time_s > 0.05                                     # the air gap at 20 V
    assert bound.iae_bound_n_s >= LEVEL_N * dead_time_s
    # the relay brakes within tau |dF/dt| of the command: it arrives a few ms later
    assert arrived * 1e-3 - 1e-3 <= bound.arrival_times_s[0] <= arrived * 1e-3 + 5e-3
    assert bound.departure_times_s == (pytest.approx(STEP.start_s),)


def test_no_registered_controller_beats_the_bound_on_a_step(bound):
    ran = []
    for name in CONTROLLERS:
        try:
            controller = make_controller(name)
        except InputError:          # e.g. the C firmware without a compiler
            continue
        result = run_closed_loop(STEP, controller, controller_name=name)
        iae = iae_n_s(result.t_s, result.command_n, result.clamp_force_n)
        assert iae >= bound.iae_bound_n_s, name
        ran.append(name)
    assert {"fuzzy-float", "fuzzy-fixed"} <= set(ran)


def test_iae_is_the_error_of_the_credited_trajectory_zero_where_held(bound):
    err = np.abs(bound.command_n - bound.bound_force_n)
    assert bound.iae_bound_n_s == pytest.approx(float(np.sum(err[:-1])) * 1e-3)
    assert np.all(err[bound.held] == 0.0)
    assert not bound.held[10] and bound.held[0] and bound.held[-1]   # departs at the step
    free = ~bound.held
    np.testing.assert_array_equal(bound.bound_force_n[free], bound.plant_force_n[free])
    after = bound.t_s > bound.arrival_times_s[-1] + 0.03
    assert np.max(np.abs(bound.plant_force_n[after] - LEVEL_N)) < HOLD_BAND_N  # it really holds


def test_a_lower_voltage_limit_gives_a_larger_bound(bound):
    low = iae_bound(STEP, voltage_limit_v=12.0)
    assert low.voltage_limit_v == 12.0
    assert low.iae_bound_n_s > 1.3 * bound.iae_bound_n_s
    with pytest.raises(InputError, match="voltage_limit_v"):
        iae_bound(STEP, voltage_limit_v=0.0)


def test_bound_is_deterministic_and_frozen(bound):
    again = iae_bound(STEP)
    assert again.iae_bound_n_s == bound.iae_bound_n_s
    np.testing.assert_array_equal(again.plant_force_n, bound.plant_force_n)
    with pytest.raises(dataclasses.FrozenInstanceError):
        bound.iae_bound_n_s = 0.0  # type: ignore[misc]
    assert "lower bound" in bound.assumptions.lower() and "20" not in bound.summary()["scenario"]


def test_release_departs_at_the_release_and_counts_the_fall():
    release = StepScenario("short-release", "", 0.26, 0.01, 0.2, level_n=8_000.0, release_s=0.2)
    b = iae_bound(release)
    assert b.departure_times_s == (pytest.approx(0.01), pytest.approx(0.2))
    fall = b.arrival_times_s[-1] - 0.2
    assert 0.005 < fall < 0.05                        # 8 kN to 0 at -20 V takes some ms
    k = int(round(0.201 * 1000))
    assert not b.held[k] and b.bound_force_n[k] > 1_000.0


def test_vcu_sampling_error_is_zero_for_steps_and_positive_for_a_ramp():
    assert vcu_sampling_iae_n_s(get_scenario("step")) == 0.0
    ramp = vcu_sampling_iae_n_s(get_scenario("ramp"))
    # staircase of 800 N every 10 ms: mean error 80 kN/s x 4.5 ms over the 0.25 s ramp
    assert ramp == pytest.approx(80_000.0 * 0.0045 * 0.25, rel=0.02)
