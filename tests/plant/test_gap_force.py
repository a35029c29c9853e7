"""Clamp force is exactly zero while the spindle is inside the pad gap (eqs 14-15)."""

from __future__ import annotations

import numpy as np
import pytest

from plant.model import I_Z_S
from plant.openloop import PROFILES, run_profile
from plant.params import load_params


@pytest.fixture(scope="module")
def fig4():
    params = load_params()
    return params, run_profile(params, PROFILES["paper-fig4"])


def test_clamp_force_exactly_zero_inside_the_gap(fig4):
    params, result = fig4
    inside = result.states[:, I_Z_S] < params.pad_gap_m
    assert inside.sum() > 10000            # both gap phases are covered
    assert np.all(result.clamp_force_n[inside] == 0.0)


def test_clamp_force_positive_in_contact(fig4):
    params, result = fig4
    deep = result.states[:, I_Z_S] > params.pad_gap_m + 1e-6
    assert deep.sum() > 1000
    assert np.all(result.clamp_force_n[deep] > 0.0)
