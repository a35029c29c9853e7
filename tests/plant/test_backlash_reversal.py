"""A voltage reversal small enough to stay inside the gear backlash leaves the clamp
force unchanged; one that crosses the backlash does not."""

from __future__ import annotations

import math

import pytest

from plant.corner import BrakeCorner
from plant.model import I_TH_C, I_TH_P, I_TH_S
from plant.params import load_params
from plant.states import held_clamp_state


def _sun_mesh_over_backlash(params, x) -> float:
    """Sun-planet deflection (eq 2) in units of the clearance B_sp (|.| < 1: free play)."""
    d = (params.sun_radius_m * x[I_TH_S] - params.sun_radius_m * x[I_TH_C]
         - params.planet_radius_m * x[I_TH_P])
    return d / params.sun_planet_backlash_m


def _pulse(corner, params, voltage_v, pulse_ms, settle_ms=100):
    extremes = []
    for k in range(pulse_ms + settle_ms):
        corner.advance(voltage_v if k < pulse_ms else 0.0, 1e-3)
        extremes.append(_sun_mesh_over_backlash(params, corner.state))
    return min(extremes), max(extremes)


@pytest.fixture()
def held():
    params = load_params()
    lead = params.screw_lead_m / (2 * math.pi)
    force = 0.6 * params.nut_static_nm / (lead - params.nut_load_m)  # screw holds it
    corner = BrakeCorner(params)
    corner.reset(held_clamp_state(params, force))
    return params, corner, force


@pytest.mark.parametrize("voltage_v", [-1.0, 1.0])
def test_small_reversal_inside_backlash_keeps_clamp_force(held, voltage_v):
    params, corner, force = held
    angle0 = corner.state[I_TH_S]
    lo, hi = _pulse(corner, params, voltage_v, pulse_ms=1)
    assert abs(corner.state[I_TH_S] - angle0) > 2e-4       # the motor did turn ...
    assert -1.0 < lo and hi < 1.0                          # ... inside the free play
    assert corner.sensors().clamp_force_n == pytest.approx(force, abs=1e-6)


def test_reversal_across_the_backlash_releases(held):
    params, corner, force = held
    lo, _ = _pulse(corner, params, -20.0, pulse_ms=20)
    assert lo < -1.0                                       # reverse flank reached
    assert corner.sensors().clamp_force_n < 0.5 * force
