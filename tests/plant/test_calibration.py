"""Calibration to the paper's Fig. 4 (+20 V 0-0.2 s, -20 V 0.2-0.4 s, 0 V to 0.6 s)."""

from __future__ import annotations

import pytest

from plant.openloop import PROFILES, run_profile
from plant.params import load_params


@pytest.fixture(scope="module")
def summary():
    return run_profile(load_params(), PROFILES["paper-fig4"]).summary()


def test_gap_closes_at_0_08_s(summary):
    assert abs(summary["gap_closed_s"] - 0.08) <= 5e-3


def test_gap_reopens_at_0_28_s(summary):
    assert abs(summary["gap_reopened_s"] - 0.28) <= 5e-3


def test_spindle_ends_behind_its_start(summary):
    assert summary["final_spindle_m"] < summary["start_spindle_m"] - 1e-5
    assert len(summary["gap_closed_all_s"]) == len(summary["gap_reopened_all_s"]) == 1


def test_profile_is_the_papers():
    profile = PROFILES["paper-fig4"]
    assert profile.segments == ((0.2, 20.0), (0.2, -20.0), (0.2, 0.0))
    assert [profile.voltage_v(t) for t in (0.0, 0.199, 0.2, 0.399, 0.4, 0.6)] == \
        [20.0, 20.0, -20.0, -20.0, 0.0, 0.0]
