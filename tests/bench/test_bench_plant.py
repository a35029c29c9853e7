"""The plant benchmark runs and its figures are consistent (no speed is asserted)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from bench.plant import measure
from plant.params import load_params

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def figures():
    return measure(load_params(), repeats=1, ref_rtol=1e-6, hil_baseline=False,
                   log=lambda _s: None)


def test_figures_are_consistent(figures):
    r = figures
    assert r["sim_s"] == pytest.approx(0.6)
    assert r["realtime_factor"] == pytest.approx(r["sim_s"] / r["rk4_wall_s_median"])
    assert r["speedup_vs_ivp"] == pytest.approx(r["ivp_baseline"]["wall_s"]
                                                / r["rk4_wall_s_median"])
    assert r["steps_per_period"] * r["dt_s"] == pytest.approx(1e-3)


def test_rk4_meets_the_accuracy_goal_and_baseline_is_as_accurate(figures):
    r = figures
    assert r["rk4_rel_force_error"] < 0.01
    if r["ivp_baseline_matches_rk4_accuracy"]:
        assert r["ivp_baseline"]["rel_force_error"] <= r["rk4_rel_force_error"]
    errors = [c["rel_force_error"] for c in r["ivp_candidates"]]
    assert errors == sorted(errors, reverse=True) or len(errors) == 1
