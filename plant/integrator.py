r"""Compiled fixed-step RK4 integrator of the EMB model, and the choice of its step.

Why classical RK4 with a fixed step
-----------------------------------
* The HIL loop advances the corner by exactly one controller period (1 ms) with the
  voltage held: a fixed step that divides the period lands on every voltage change
  without event handling, gives bit-identical results for identical inputs
  (lockstep determinism) and a constant cost per period (real time).
* The model's stiffness is oscillatory: lightly damped gear, screw and caliper modes
  (eigenvalues close to the imaginary axis). RK4's stability region covers the
  imaginary axis up to |lambda| dt = 2.83 and the negative real axis up to 2.785;
  forward Euler and Heun are unstable on undamped modes, and an implicit method
  would spend its Newton iterations on switching non-smooth terms (backlash, pad
  contact, stick-slip) for no gain at these step sizes.
* The whole inner loop (``advance``) is one numba function: no Python per substep.

The step follows from the fastest mode
--------------------------------------
``eigen_analysis(params)`` linearises the model (central differences of the compiled
RHS) at three operating points that cover its regimes and returns every eigenvalue:

* ``gap``: driving forward in gap mode, every gear clearance closed, frictions slipping;
* ``contact``: clamping at ~20 kN, pad in contact, caliper deflected, slipping;
* ``stick``: at rest, clearances centred, every friction in its stick band (this
  adds the stick relaxation poles -1/tau).

``choose_step_s`` takes ``dt_max = 2.785 / max|lambda|`` (RK4's real-axis limit, the
stricter of the two), applies a safety factor 0.8, and returns the largest
``period / n`` (n integer) below that, so the step divides the 1 ms period. The step
is stability-limited, not accuracy-limited: on Fig. 4 the clamp-force error against
LSODA (rtol 1e-8) stays within 2e-5 of the peak and the gap events within 1.1 us for
every n from 86 down to 52 steps per ms (`emb-hil bench plant` reports the error of the
chosen step). The 0.8 keeps a 20 % margin for states that the three linearisation
points do not cover and RK4 damps the parasitic gear modes
(|R(lambda dt)| = 0.44 per step for the fastest mode) instead of resolving them.
For the default parameters (``python -m plant.integrator`` prints the table), the
oscillatory modes are 22.5 kHz (planet spin between the sun and ring meshes),
17.9 kHz (planet revolution on the carrier pins), 5.1 kHz gap / 6.2 kHz contact
(spindle on the screw, + pad), 4.2 kHz (nut torsion) and 1.2-1.4 kHz (caliper on K_c);
real poles -850 and -150 1/s (current, rotor), -7 1/s (force build-up in contact) and
-5000 1/s (stick relaxation). max |lambda| = 1.42e5 1/s (the 22.5 kHz mode,
-1.0e4 +- 1.417e5 j), so dt_max = 2.785 / 1.42e5 = 1.96e-5 s; x 0.8 = 1.57e-5 s, and
the largest 1 ms / n below it is 1 ms / 64 = 15.625 us. Halving it moves the Fig. 4
events by < 0.1 ms (tests/plant/test_step_convergence.py); 1.5 x dt_max diverges
(tests/plant/test_step_size.py).

A bounded number of steps per period
------------------------------------
A parameter set is only usable when this step stays within
``MAX_STEPS_PER_PERIOD = 256`` RK4 steps per 1 ms period, i.e. a fastest mode
``|lambda| <= 256 x 0.8 x 2.785 / 1 ms = 5.70e5 1/s`` (``max_stable_rate_per_s``):

* cost per period: one RK4 step of the compiled model takes ~0.15 us, so 256 steps
  are ~40 us, < 5 % of the 1 ms period on one core. The corner node shares two cores
  with the ECU, VCU and recorder nodes and must finish its advance well inside the
  period; at 64 steps the default set runs ~100 x faster than real time, at 256 the
  margin is still > 20 x.
* headroom: 256 = 4 x the default set's 64 steps, i.e. modes up to 4 x faster than the
  default 22.5 kHz gear mode (a stiffness x 16 or an inertia / 16 on the fastest
  element) are accepted. Beyond that the set is not a brake corner this model was
  built for but a typo in a mass or a stiffness (1e-6 kg needs ~3e6 steps per period).
* memory: the open loop (plant/openloop.py) stores every step, 13 float64 = 104 B,
  so the bound caps it at 26.6 kB per simulated ms (21 MB for a 0.8 s profile); the
  step count is the only allocation size a parameter set controls.

``check_step(params)`` gives that figure (infinite when the linearisation overflows)
for :func:`plant.params.check_physics`, which refuses a set beyond the bound when it
is loaded and names the key to blame; ``choose_step_s`` refuses it as well.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from dataclasses import dataclass

import numba as nb
import numpy as np

from firmware_model.errors import InputError
from plant.model import N_STATES, pack_params, rhs
from plant.params import PlantParams, load_params

RK4_REAL_AXIS_LIMIT = 2.785   # |lambda| dt where RK4 loses stability on the negative real axis
STEP_SAFETY = 0.8             # fraction of the stability limit actually used
CONTROL_PERIOD_S = 1e-3       # the step must divide the ECU period
MAX_STEPS_PER_PERIOD = 256    # most RK4 steps per control period a parameter set may need


@nb.njit(cache=True, error_model="numpy")
def _rk4_step(x, voltage_v, dt, p, k1, k2, k3, k4, tmp):
    n = N_STATES
    rhs(x, voltage_v, p, k1)
    for j in range(n):
        tmp[j] = x[j] + 0.5 * dt * k1[j]
    rhs(tmp, voltage_v, p, k2)
    for j in range(n):
        tmp[j] = x[j] + 0.5 * dt * k2[j]
    rhs(tmp, voltage_v, p, k3)
    for j in range(n):
        tmp[j] = x[j] + dt * k3[j]
    rhs(tmp, voltage_v, p, k4)
    for j in range(n):
        x[j] += dt / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])


@nb.njit(cache=True, error_model="numpy")
def _rk4_work_arrays():
    """The scratch arrays of ``_rk4_step``: k1, k2, k3, k4 and the stage state, N_STATES each."""
    n = N_STATES
    return np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n)


@nb.njit(cache=True, error_model="numpy")
def advance(x: np.ndarray, voltage_v: float, n_steps: int, dt: float, last_dt: float,
            p: np.ndarray) -> bool:
    """Integrate ``x`` in place: ``n_steps`` RK4 steps of ``dt`` then one of ``last_dt``
    (skipped when 0), voltage held. The whole loop runs compiled. Returns False when
    the state became non-finite."""
    k1, k2, k3, k4, tmp = _rk4_work_arrays()
    for _ in range(n_steps):
        _rk4_step(x, voltage_v, dt, p, k1, k2, k3, k4, tmp)
    if last_dt > 0.0:
        _rk4_step(x, voltage_v, last_dt, p, k1, k2, k3, k4, tmp)
    for j in range(N_STATES):
        if not math.isfinite(x[j]):
            return False
    return True


@nb.njit(cache=True, error_model="numpy")
def advance_record(x: np.ndarray, voltage_v: float, n_steps: int, dt: float,
                   p: np.ndarray, out: np.ndarray, row0: int) -> None:
    """Like ``advance`` (whole steps only) but stores the state after every step in
    ``out[row0 + k]``, k = 0 .. n_steps-1."""
    k1, k2, k3, k4, tmp = _rk4_work_arrays()
    for k in range(n_steps):
        _rk4_step(x, voltage_v, dt, p, k1, k2, k3, k4, tmp)
        for j in range(N_STATES):
            out[row0 + k, j] = x[j]


def compiled_code_cached(recording: bool = False) -> bool:
    """True when numba's on-disk cache holds the compiled loop (:func:`advance`, or
    :func:`advance_record` with ``recording``), so a first call loads it (a few tenths
    of a second) instead of compiling it (several seconds: the first run after an
    install, or after plant/model.py, integrator.py or params.py changed, which
    :mod:`plant._numba_cache` detects). Reads the cache's index file only."""
    function = advance_record if recording else advance
    try:
        index_path = function._cache._cache_file._index_path  # noqa: SLF001 - numba's cache
    except AttributeError:
        return False
    return os.path.isfile(index_path)


def split_duration(duration_s: float, dt_s: float) -> tuple[int, float]:
    """(whole steps, remainder step) for ``duration_s``; a remainder below 1e-9 dt is
    dropped so that 1 ms / 1e-5 s gives exactly 100 steps."""
    ratio = duration_s / dt_s
    n = int(round(ratio))
    if abs(ratio - n) <= 1e-9 * max(1.0, ratio):
        return n, 0.0
    n = int(math.floor(ratio))
    return n, duration_s - n * dt_s


# ---------------------------------------------------------------------------- step size
def _operating_points(params: PlantParams) -> dict[str, np.ndarray]:
    """States in each regime (see module docstring), clearances closed in the drive
    direction with a small margin so that finite differences stay in one regime."""
    r_s, r_p, r_n = params.sun_radius_m, params.planet_radius_m, params.carrier_radius_m
    r_r = r_n + r_p
    lead = params.lead_m_per_rad
    n_ratio = params.gear_ratio
    points: dict[str, np.ndarray] = {}
    points["stick"] = np.zeros(N_STATES)   # at rest, clearances centred: every friction sticks
    for name, force_n, speed_scale in (("gap", 300.0, 1.0), ("contact", 2.0e4, 0.3)):
        x = np.zeros(N_STATES)
        w_s = 150.0 * speed_scale
        w_c = w_s / n_ratio
        w_p = r_r / r_p * w_c
        w_n = w_c
        # torque at the nut, mesh forces, with deflections beyond each clearance
        t_n = lead * force_n
        f_pn = t_n / r_n
        f_sp = f_pn * r_n / (r_s + r_r) * 1.0
        f_pr = f_sp
        th_c = 1.0
        th_n = th_c - (params.planet_pin_backlash_m + f_pn / params.planet_pin_n_per_m
                       + 1e-7) / r_n
        th_p = (r_r * th_c + params.planet_ring_backlash_m + f_pr / params.planet_ring_mesh_n_per_m
                + 1e-7) / r_p
        th_s = (r_s * th_c + r_p * th_p + params.sun_planet_backlash_m
                + f_sp / params.sun_planet_mesh_n_per_m + 1e-7) / r_s
        if name == "contact":
            z_b = -force_n / params.caliper_n_per_m
            z_s = params.pad_gap_m + force_n / params.pad_n_per_m
        else:
            z_b = 0.0
            z_s = 0.0
        th_n_z = (z_s - z_b + params.nut_spindle_backlash_m + force_n / params.nut_spindle_n_per_m
                  + 1e-8) / lead
        # shift the whole gear train so that the nut sits at th_n_z
        shift = th_n_z - th_n
        th_n += shift
        th_c += shift
        th_p += r_r / r_p * shift
        th_s += n_ratio * shift
        x[1], x[2], x[3], x[4], x[5], x[6], x[7], x[8] = th_s, w_s, th_p, w_p, th_c, w_c, th_n, w_n
        x[9], x[10], x[11], x[12] = z_s, lead * w_n, z_b, -1e-2
        x[0] = 1.0
        points[name] = x
    return points


def jacobian(x: np.ndarray, voltage_v: float, p: np.ndarray) -> np.ndarray:
    """Central-difference Jacobian of the compiled RHS at ``x``."""
    jac = np.empty((N_STATES, N_STATES))
    fp = np.empty(N_STATES)
    fm = np.empty(N_STATES)
    for j in range(N_STATES):
        # angles: 1e-9 rad; spindle/caliper positions: 1e-11 m (well inside the 1e-8 m
        # regime margins of _operating_points); currents and speeds: relative 1e-9.
        if j in (1, 3, 5, 7):
            h = 1e-9
        elif j in (9, 11):
            h = 1e-11
        else:
            h = 1e-9 * max(1.0, abs(x[j]))
        xp = x.copy()
        xm = x.copy()
        xp[j] += h
        xm[j] -= h
        rhs(xp, voltage_v, p, fp)
        rhs(xm, voltage_v, p, fm)
        jac[:, j] = (fp - fm) / (2 * h)
    return jac


def eigen_analysis(params: PlantParams) -> dict[str, np.ndarray]:
    """Eigenvalues (1/s) of the linearised model at each operating point."""
    p = pack_params(params)
    return {name: np.linalg.eigvals(jacobian(x, 10.0 if name != "stick" else 0.0, p))
            for name, x in _operating_points(params).items()}


def fastest_mode(params: PlantParams) -> tuple[float, str, complex]:
    """(max |lambda| in 1/s, operating point, that eigenvalue)."""
    best = (0.0, "", 0j)
    for name, eig in eigen_analysis(params).items():
        k = int(np.argmax(np.abs(eig)))
        if abs(eig[k]) > best[0]:
            best = (float(abs(eig[k])), name, complex(eig[k]))
    return best


def _steps_per_period(lam: float, period_s: float) -> int:
    """RK4 steps per ``period_s`` (s) for a fastest mode ``lam`` = max|lambda| (1/s)."""
    dt_max = RK4_REAL_AXIS_LIMIT / lam
    return math.ceil(period_s / (STEP_SAFETY * dt_max) - 1e-9)


def max_stable_rate_per_s(period_s: float = CONTROL_PERIOD_S,
                          max_steps: int = MAX_STEPS_PER_PERIOD) -> float:
    """Largest max|lambda| (1/s) that ``max_steps`` RK4 steps per ``period_s`` (s) integrate."""
    return max_steps * STEP_SAFETY * RK4_REAL_AXIS_LIMIT / period_s


@dataclass(frozen=True)
class StepCheck:
    """The stable-step figures of one parameter set at one control period.

    ``rate_per_s`` is max|lambda| (1/s), ``math.inf`` when the linearised model is not
    finite (an overflowing parameter); ``steps`` is the number of RK4 steps per period
    it needs (``math.inf`` likewise); ``point`` the operating point of that mode.
    """

    rate_per_s: float
    point: str
    eigenvalue: complex
    steps: float
    period_s: float
    max_steps: int

    @property
    def ok(self) -> bool:
        """True when the set integrates within ``max_steps`` steps per period."""
        return self.steps <= self.max_steps


def _fastest_at(params: PlantParams, points: tuple[str, ...] | None = None
                ) -> tuple[float, str, complex]:
    """Like ``fastest_mode`` (optionally at some operating points only), but
    (inf, point, nan) instead of an exception or a NaN when the linearisation
    overflows."""
    best = (0.0, "", 0j)
    with np.errstate(all="ignore"):
        try:
            p = pack_params(params)
            ops = _operating_points(params)
        except (OverflowError, ZeroDivisionError, FloatingPointError):
            return math.inf, "", complex(math.nan, 0.0)
        for name, x in ops.items():
            if points is not None and name not in points:
                continue
            if not np.all(np.isfinite(x)):
                return math.inf, name, complex(math.nan, 0.0)
            jac = jacobian(x, 10.0 if name != "stick" else 0.0, p)
            if not np.all(np.isfinite(jac)):
                return math.inf, name, complex(math.nan, 0.0)
            try:
                eig = np.linalg.eigvals(jac)
            except np.linalg.LinAlgError:
                return math.inf, name, complex(math.nan, 0.0)
            k = int(np.argmax(np.abs(eig)))
            if not math.isfinite(abs(eig[k])):
                return math.inf, name, complex(math.nan, 0.0)
            if abs(eig[k]) > best[0]:
                best = (float(abs(eig[k])), name, complex(eig[k]))
    return best


def check_step(params: PlantParams, period_s: float = CONTROL_PERIOD_S,
               max_steps: int = MAX_STEPS_PER_PERIOD,
               points: tuple[str, ...] | None = None) -> StepCheck:
    """The RK4 steps per ``period_s`` (s) that ``params`` needs, against ``max_steps``.

    The same analysis as ``choose_step_s`` (fastest linearised mode, RK4 real-axis
    limit, safety factor), but it never raises: an overflowing set gives infinity.
    ``points`` restricts the analysis to some operating points (for sensitivities).
    """
    lam, point, eig = _fastest_at(params, points)
    if not math.isfinite(lam):
        steps = math.inf
    elif lam > 0.0:
        steps = float(_steps_per_period(lam, period_s))
    else:
        steps = 1.0
    return StepCheck(lam, point, eig, steps, period_s, max_steps)


def choose_step_s(params: PlantParams, period_s: float = CONTROL_PERIOD_S) -> float:
    """Largest period/n below STEP_SAFETY x RK4's stability limit for the fastest mode.

    Raises InputError when n would exceed ``MAX_STEPS_PER_PERIOD`` (a set that
    :func:`plant.params.load_params` refuses, built without it).
    """
    check = check_step(params, period_s)
    if not check.ok:
        raise InputError(
            f"PlantParams: the fastest linearised mode (|lambda| = {check.rate_per_s:.3g} 1/s) "
            f"needs {check.steps:.3g} RK4 steps per {period_s:g} s period, at most "
            f"{MAX_STEPS_PER_PERIOD} (plant.params.check_physics names the key)")
    return period_s / _steps_per_period(check.rate_per_s, period_s)


def step_report(params: PlantParams) -> str:
    """Human-readable table of the modes and the step derivation."""
    lines = []
    for name, eig in eigen_analysis(params).items():
        osc = sorted({round(abs(e.imag) / (2 * math.pi), -1) for e in eig if abs(e.imag) > 1.0},
                     reverse=True)
        real = sorted(e.real for e in eig if abs(e.imag) <= 1.0)
        lines.append(f"{name:8s} max|lambda| = {np.max(np.abs(eig)):.3e} 1/s; "
                     f"oscillatory modes [Hz]: {', '.join(f'{f:.0f}' for f in osc)}; "
                     f"real poles [1/s]: {', '.join(f'{r:.3g}' for r in real)}")
    lam, where, eig = fastest_mode(params)
    dt_max = RK4_REAL_AXIS_LIMIT / lam
    lines.append(f"fastest mode: |lambda| = {lam:.3e} 1/s at '{where}' ({eig:.4g}, "
                 f"{abs(eig.imag) / (2 * math.pi):.0f} Hz)")
    lines.append(f"RK4 stability limit dt_max = {RK4_REAL_AXIS_LIMIT}/|lambda| = {dt_max:.3e} s; "
                 f"x {STEP_SAFETY} and dividing 1 ms: dt = {choose_step_s(params):.3e} s")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m plant.integrator",
                                     description="Print the linearised modes and the RK4 step.")
    parser.add_argument("--params", help="parameter TOML (default: plant/data/emb_default.toml)")
    args = parser.parse_args(argv)
    try:
        params = load_params(args.params)
    except InputError as err:
        print(f"{parser.prog}: error: {err}", file=sys.stderr)
        return 2
    print(step_report(params))
    return 0


if __name__ == "__main__":
    sys.exit(main())
