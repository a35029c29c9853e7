"""Static friction (Karnopp stick model) really holds a torque below breakaway.

Two elements: the motor rotor (M_s0) from rest, and the screw nut (M_n0 + M_n1 F)
holding a clamp force with the gear train unloaded (every clearance centred). A
regularised sgn (tanh) would creep in both cases; a stick model must not move at all.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from plant.corner import BrakeCorner
from plant.model import I_TH_S
from plant.params import load_params
from plant.states import held_clamp_state


def _sun_breakaway_voltage(params) -> float:
    """Voltage whose stall torque K_t V / R equals the sun's static friction M_s0."""
    return params.sun_static_nm * params.resistance_ohm / params.torque_constant_nm_per_a


def test_rotor_holds_below_breakaway():
    params = load_params()
    corner = BrakeCorner(params)
    corner.advance(0.9 * _sun_breakaway_voltage(params), 0.3)
    assert corner.sensors().motor_current_a > 0.1           # torque is applied ...
    assert corner.state[I_TH_S] == 0.0                      # ... and nothing moves
    assert corner.sensors().motor_speed_rad_s == 0.0


def test_rotor_breaks_away_above_breakaway():
    params = load_params()
    corner = BrakeCorner(params)
    corner.advance(1.1 * _sun_breakaway_voltage(params), 0.3)
    assert corner.state[I_TH_S] > 1e-3


def _nut_breakaway_force_n(params) -> float:
    """Clamp force whose screw torque (p/2pi) F equals the nut's friction M_n0 + M_n1 F."""
    lead = params.screw_lead_m / (2 * math.pi)
    return params.nut_static_nm / (lead - params.nut_load_m)


def test_screw_holds_clamp_force_below_breakaway():
    params = load_params()
    corner = BrakeCorner(params)
    force = 0.9 * _nut_breakaway_force_n(params)
    corner.reset(held_clamp_state(params, force))
    start = corner.state
    corner.advance(0.0, 0.3)
    assert corner.sensors().clamp_force_n == pytest.approx(force, abs=1e-6)
    np.testing.assert_allclose(corner.state, start, rtol=0, atol=1e-12)


def test_screw_backdrives_above_breakaway():
    params = load_params()
    corner = BrakeCorner(params)
    force = 1.1 * _nut_breakaway_force_n(params)
    corner.reset(held_clamp_state(params, force))
    corner.advance(0.0, 0.3)
    assert corner.sensors().clamp_force_n < force - 5.0
