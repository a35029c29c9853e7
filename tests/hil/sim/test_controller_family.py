"""The controller family in the closed loop: each integer law against its float
reference, and the goals of issue 18 the laws with integral action reach."""

from __future__ import annotations

import numpy as np
import pytest

from hil.scenarios import SCENARIOS
from hil.sim.closed_loop import make_controller, run_closed_loop
from hil.sim.metrics import overshoot_pct, steady_state_error_n
from plant.corner import BrakeCorner

LAWS = ("pi", "fuzzy-rate")
SCENES = ("paper-fig7", "step")


@pytest.fixture(scope="module")
def runs():
    corner = BrakeCorner()
    return {(law, kind, s): run_closed_loop(SCENARIOS[s], make_controller(f"{law}-{kind}"), corner)
            for law in LAWS for kind in ("fixed", "float") for s in SCENES}


@pytest.mark.parametrize("law", LAWS)
@pytest.mark.parametrize("scenario", SCENES)
def test_integer_law_follows_its_float_reference(runs, law, scenario):
    fixed, ref = runs[law, "fixed", scenario], runs[law, "float", scenario]
    deviation = float(np.max(np.abs(fixed.clamp_force_n - ref.clamp_force_n)))
    assert deviation <= 0.005 * SCENARIOS[scenario].peak_n


@pytest.mark.parametrize(("law", "scenario"), [("fuzzy-rate", "paper-fig7"),
                                               ("fuzzy-rate", "step"), ("pi", "step")])
def test_integral_action_holds_the_step_within_ten_newtons(runs, law, scenario):
    """(The PI's integrator, limited by the 2 % overshoot goal, is still 17 N short at the
    end of paper-fig7: it is not in this list.)"""
    r = runs[law, "fixed", scenario]
    assert abs(steady_state_error_n(r.command_n, r.clamp_force_n)) <= 10.0


@pytest.mark.parametrize("scenario", SCENES)
def test_fuzzy_rate_overshoots_at_most_two_percent_and_holds_without_ripple(runs, scenario):
    r = runs["fuzzy-rate", "fixed", scenario]
    assert overshoot_pct(r.command_n, r.clamp_force_n) <= 2.0
    last = r.voltage_v[-100:]  # the last 100 ms of the hold
    assert float(np.ptp(last)) <= 0.5


def test_the_paper_law_misses_the_hold_goal_that_the_family_reaches():
    """The baseline the family must beat: no voltage at zero error, so it settles short."""
    r = run_closed_loop(SCENARIOS["paper-fig7"], make_controller("fuzzy-fixed"), BrakeCorner())
    assert steady_state_error_n(r.command_n, r.clamp_force_n) > 100.0
