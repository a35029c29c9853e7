"""The same model through ``scipy.integrate.solve_ivp``: the accuracy reference and the
benchmark baseline for the compiled fixed-step RK4.

The right-hand side is the very same compiled ``plant.model.rhs`` (so a comparison
measures the integrators, not two codings of the model). Each constant-voltage segment
of a profile is one ``solve_ivp`` call (the input is discontinuous at segment
boundaries; restarting there is what a variable-step solver needs). Gap events are
located by solve_ivp's root finder on z_s - BG.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from plant.model import N_STATES, clamp_force_n, pack_params, rest_state, rhs
from plant.params import PlantParams


# Size of each state (plant.model layout): current 1 A, angles 1 rad, speeds 100 rad/s,
# z_s 1e-3 m, z_b 1e-4 m, linear speeds 1e-2 m/s.
_STATE_SCALE = np.array([1, 1, 100, 1, 100, 1, 100, 1, 100, 1e-3, 1e-2, 1e-4, 1e-2])


def default_atol(rtol: float) -> np.ndarray:
    """Per-state absolute tolerances: each state's size times ``rtol`` x 1e-3."""
    return rtol * 1e-3 * _STATE_SCALE


@dataclass(frozen=True)
class IvpResult:
    """Dense trajectory of a reference run."""

    t_s: np.ndarray                 # (n,) sample times, s
    states: np.ndarray              # (n, 13) states
    clamp_force_n: np.ndarray       # (n,) inner-pad force, N
    gap_closed_s: tuple[float, ...]     # z_s rising through BG
    gap_reopened_s: tuple[float, ...]   # z_s falling through BG
    n_rhs: int                      # right-hand-side evaluations
    wall_s: float                   # wall time of the solve_ivp calls, s
    cpu_s: float                    # CPU time of this thread in those calls, s


def simulate_ivp(params: PlantParams, segments: list[tuple[float, float]],
                 t_eval_dt_s: float = 1e-4, method: str = "Radau", rtol: float = 1e-8,
                 atol: float | None = None, max_step_s: float = np.inf) -> IvpResult:
    """Integrate ``segments`` ((duration_s, voltage_v), ...) from rest with solve_ivp.

    ``atol`` defaults to ``default_atol(rtol)`` (per-state, scaled to each state's size).
    """
    p = pack_params(params)
    gap = params.pad_gap_m
    if atol is None:
        atol_arr = default_atol(rtol)
    else:
        atol_arr = np.full(N_STATES, atol)
    counter = [0]

    def fun_for(voltage_v: float):
        out = np.empty(N_STATES)

        def fun(_t: float, y: np.ndarray) -> np.ndarray:
            counter[0] += 1
            rhs(y, voltage_v, p, out)
            return out.copy()
        return fun

    def gap_event(_t: float, y: np.ndarray) -> float:
        return y[9] - gap

    ts: list[np.ndarray] = []
    ys: list[np.ndarray] = []
    closed: list[float] = []
    reopened: list[float] = []
    x = rest_state()
    t0 = 0.0
    wall = 0.0
    cpu = 0.0
    for duration_s, voltage_v in segments:
        t_end = t0 + duration_s
        n_eval = int(round(duration_s / t_eval_dt_s))
        t_eval = t0 + t_eval_dt_s * np.arange(1, n_eval + 1)
        t_eval[-1] = t_end
        start, cpu0 = time.perf_counter(), time.thread_time()
        sol = solve_ivp(fun_for(voltage_v), (t0, t_end), x, method=method, t_eval=t_eval,
                        rtol=rtol, atol=atol_arr, events=gap_event, max_step=max_step_s)
        wall += time.perf_counter() - start
        cpu += time.thread_time() - cpu0
        if sol.status != 0:
            raise RuntimeError(f"solve_ivp failed: {sol.message}")
        for te, ye in zip(sol.t_events[0], sol.y_events[0]):
            # classify by the spindle speed at the crossing
            (closed if ye[10] > 0 else reopened).append(float(te))
        ts.append(sol.t)
        ys.append(sol.y.T)
        x = sol.y[:, -1].copy()
        t0 = t_end
    t = np.concatenate(ts)
    states = np.concatenate(ys)
    force = np.array([clamp_force_n(s, p) for s in states])
    return IvpResult(t, states, force, tuple(closed), tuple(reopened), counter[0], wall, cpu)
