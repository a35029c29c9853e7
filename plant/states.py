"""Named model states (layout in plant.model): rest, and a clamp held at rest."""

from __future__ import annotations

import math

import numpy as np

from plant.model import I_TH_C, I_TH_N, I_TH_P, I_TH_S, I_Z_B, I_Z_S, rest_state
from plant.params import PlantParams


def held_clamp_state(params: PlantParams, clamp_force_n: float) -> np.ndarray:
    """Static equilibrium at ``clamp_force_n`` (N, >= 0) with every gear clearance centred.

    Pad, screw and caliper carry the force (z_s = BG + F/K_sp1, z_b = -F/K_c, screw
    deflected B_ns + F/K_ns); the gear train is shifted rigidly with the nut and
    unloaded (sun-planet, planet-ring and pin dead zones centred); all speeds and the
    current are zero. The nut's static friction must hold the screw torque
    (p/2pi) F for this to stay at rest: F below M_n0 / (p/2pi - M_n1).
    """
    if not (math.isfinite(clamp_force_n) and clamp_force_n >= 0.0):
        raise ValueError(f"clamp_force_n must be finite and >= 0, got {clamp_force_n!r}")
    lead = params.lead_m_per_rad
    f = clamp_force_n
    x = rest_state()
    z_s = params.pad_gap_m + f / params.pad_n_per_m
    z_b = -f / params.caliper_n_per_m
    th_n = (z_s - z_b + params.nut_spindle_backlash_m + f / params.nut_spindle_n_per_m) / lead
    th_c = th_n                                                     # pin clearance centred
    th_p = (params.carrier_radius_m + params.planet_radius_m) * th_c / params.planet_radius_m
    th_s = params.gear_ratio * th_c                                 # sun mesh centred
    x[I_TH_S], x[I_TH_P], x[I_TH_C], x[I_TH_N] = th_s, th_p, th_c, th_n
    x[I_Z_S], x[I_Z_B] = z_s, z_b
    return x
