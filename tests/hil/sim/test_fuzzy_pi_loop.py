"""The two-input fuzzy PI in the closed loop: the hold goal on steps, the overshoot goal,
and the full ECU task reproducing the bare controller."""

from __future__ import annotations

import numpy as np
import pytest

from hil.scenarios import SCENARIOS
from hil.sim.closed_loop import make_controller, run_closed_loop
from hil.sim.metrics import overshoot_pct, steady_state_error_n
from plant.corner import BrakeCorner


@pytest.fixture(scope="module")
def runs():
    corner = BrakeCorner()
    return {s: run_closed_loop(SCENARIOS[s], make_controller("fuzzy-pi-fixed"), corner)
            for s in ("paper-fig7", "step")}


@pytest.mark.parametrize("scenario", ["paper-fig7", "step"])
def test_the_step_is_held_within_ten_newtons_and_two_percent_overshoot(runs, scenario):
    r = runs[scenario]
    assert abs(steady_state_error_n(r.command_n, r.clamp_force_n)) <= 10.0
    assert overshoot_pct(r.command_n, r.clamp_force_n) <= 2.0
    assert float(np.ptp(r.voltage_v[-100:])) <= 0.5  # the last 100 ms of the hold


def test_the_full_ecu_task_reproduces_the_bare_controller():
    scenario, corner = SCENARIOS["release"], BrakeCorner()
    bare = run_closed_loop(scenario, make_controller("fuzzy-pi-fixed"), corner)
    full = run_closed_loop(scenario, make_controller("ecu-fuzzy-pi"), corner)
    assert np.array_equal(bare.voltage_raw, full.voltage_raw)
    assert np.count_nonzero(full.voltage_raw) > 100
