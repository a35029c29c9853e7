"""`emb-hil bench plant`: the plant's real-time factor and its speed-up over solve_ivp.

Both measured in the same run, on one core (one thread), on the paper's Fig. 4 profile
(0.6 s). Every figure is given by wall time and by the thread's CPU time: on a shared,
loaded machine the CPU time is the stable measure of the one-core cost.

1. Real-time factor: ``BrakeCorner`` driven exactly like the ECU loop, 600 calls of
   ``advance(voltage, 1 ms)`` + ``sensors()``; simulated s per wall s (median and best
   of ``--repeats`` runs before and ``--repeats`` runs after the solve_ivp runs).
2. Reference: LSODA at ``--ref-rtol`` (tight) with the clamp force sampled every 1 ms.
   RK4's accuracy = max |F_rk4 - F_ref| over the 600 samples, relative to the peak.
3. Baseline at the same accuracy: LSODA (same compiled RHS, one solve_ivp call per
   constant-voltage segment) at rtol = 1e-3, 1e-4, ...; the loosest tolerance whose
   error is <= RK4's is the baseline. Speed-up = its wall time / RK4's wall time.
4. (unless --no-hil-baseline) the HIL way of using solve_ivp: one call per 1 ms
   period (restarted each period, as a voltage may change every period), from the
   baseline tolerance tightened by 10x until it is as accurate as RK4.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

from plant.corner import BrakeCorner
from plant.model import N_STATES, clamp_force_n, pack_params, rest_state, rhs
from plant.openloop import PROFILES
from plant.params import PlantParams, load_params
from plant.reference_ivp import default_atol, simulate_ivp

NAME = "plant"
HELP = "plant real-time factor (1 ms advances) and speed-up over solve_ivp at equal accuracy"
DESCRIPTION = __doc__
PERIOD_S = 1e-3


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--params", metavar="FILE", help="plant parameter TOML")
    parser.add_argument("--repeats", type=int, default=5, help="RK4 timing repeats (default 5)")
    parser.add_argument("--ref-rtol", type=float, default=1e-8,
                        help="rtol of the LSODA reference (default 1e-8)")
    parser.add_argument("--no-hil-baseline", action="store_true",
                        help="skip solve_ivp restarted every 1 ms (the slowest part)")
    parser.add_argument("--json", metavar="PATH", help="write the figures as JSON")


def _corner_run(corner: BrakeCorner, voltages: list[float]) -> tuple[np.ndarray, float, float]:
    """(forces, wall s, CPU s of this thread)."""
    corner.reset()
    forces = np.empty(len(voltages))
    start, cpu0 = time.perf_counter(), time.thread_time()
    for k, v in enumerate(voltages):
        corner.advance(v, PERIOD_S)
        forces[k] = corner.sensors().clamp_force_n
    return forces, time.perf_counter() - start, time.thread_time() - cpu0


def _ivp_per_period(params: PlantParams, voltages: list[float],
                    rtol: float) -> tuple[np.ndarray, float, float]:
    """solve_ivp restarted every 1 ms period (how a HIL loop would have to call it)."""
    p = pack_params(params)
    out = np.empty(N_STATES)
    x = rest_state()
    atol = default_atol(rtol)
    forces = np.empty(len(voltages))
    start, cpu0 = time.perf_counter(), time.thread_time()
    for k, v in enumerate(voltages):
        def fun(_t, y, v=v):
            rhs(y, v, p, out)
            return out.copy()
        sol = solve_ivp(fun, (k * PERIOD_S, (k + 1) * PERIOD_S), x, method="LSODA",
                        rtol=rtol, atol=atol)
        x = sol.y[:, -1].copy()
        forces[k] = clamp_force_n(x, p)
    return forces, time.perf_counter() - start, time.thread_time() - cpu0


def measure(params: PlantParams, repeats: int = 5, ref_rtol: float = 1e-8,
            hil_baseline: bool = True, log=print) -> dict:
    profile = PROFILES["paper-fig4"]
    n = int(round(profile.duration_s / PERIOD_S))
    voltages = [profile.voltage_v(k * PERIOD_S) for k in range(n)]
    sim_s = n * PERIOD_S
    corner = BrakeCorner(params)
    _corner_run(corner, voltages[:5])                      # load the compiled code
    walls, cpus = [], []
    for r in range(repeats):
        forces_rk4, wall, cpu = _corner_run(corner, voltages)
        walls.append(wall)
        cpus.append(cpu)
        log(f"  RK4 repeat {r + 1}/{repeats}: {wall * 1e3:.1f} ms wall, {cpu * 1e3:.1f} ms CPU")
    log(f"  reference: LSODA rtol={ref_rtol:g} ...")
    ref = simulate_ivp(params, list(profile.segments), t_eval_dt_s=PERIOD_S, method="LSODA",
                       rtol=ref_rtol)
    peak = float(ref.clamp_force_n.max())
    err_rk4 = float(np.max(np.abs(forces_rk4 - ref.clamp_force_n)) / peak)
    candidates = []
    baseline = None
    for rtol in (1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8):
        if rtol <= ref_rtol:
            break
        run = simulate_ivp(params, list(profile.segments), t_eval_dt_s=PERIOD_S,
                           method="LSODA", rtol=rtol)
        err = float(np.max(np.abs(run.clamp_force_n - ref.clamp_force_n)) / peak)
        candidates.append({"rtol": rtol, "wall_s": run.wall_s, "cpu_s": run.cpu_s,
                           "n_rhs": run.n_rhs, "rel_force_error": err})
        log(f"  LSODA rtol={rtol:g}: {run.wall_s:.2f} s wall, {run.cpu_s:.2f} s CPU, "
            f"{run.n_rhs} RHS calls, error {err:.2e} of peak")
        if err <= err_rk4:
            baseline = candidates[-1]
            break
    if baseline is None:       # nothing matched: compare with the tightest tried (favours it)
        baseline = candidates[-1]
    # RK4 again after the baselines: the machine's load drifts; use all repeats
    for r in range(repeats):
        _, wall, cpu = _corner_run(corner, voltages)
        walls.append(wall)
        cpus.append(cpu)
    log(f"  RK4 after the baselines: median {statistics.median(walls[repeats:]) * 1e3:.1f} ms "
        f"wall, {statistics.median(cpus[repeats:]) * 1e3:.1f} ms CPU")
    wall_rk4 = statistics.median(walls)
    cpu_rk4 = statistics.median(cpus)
    result = {
        "profile": profile.name,
        "sim_s": sim_s,
        "dt_s": corner.dt_s,
        "steps_per_period": int(round(PERIOD_S / corner.dt_s)),
        "rk4_wall_s_median": wall_rk4,
        "rk4_wall_s_best": min(walls),
        "rk4_cpu_s_median": cpu_rk4,
        "rk4_us_per_period": wall_rk4 / n * 1e6,
        "realtime_factor": sim_s / wall_rk4,
        "realtime_factor_best": sim_s / min(walls),
        "realtime_factor_cpu": sim_s / cpu_rk4,
        "reference_rtol": ref_rtol,
        "reference_wall_s": ref.wall_s,
        "peak_clamp_force_n": peak,
        "rk4_rel_force_error": err_rk4,
        "ivp_candidates": candidates,
        "ivp_baseline": baseline,
        "ivp_baseline_matches_rk4_accuracy": baseline["rel_force_error"] <= err_rk4,
        "speedup_vs_ivp": baseline["wall_s"] / wall_rk4,
        "speedup_vs_ivp_cpu": baseline["cpu_s"] / cpu_rk4,
    }
    if hil_baseline:
        rtol = baseline["rtol"]
        while True:
            log(f"  LSODA restarted every 1 ms, rtol={rtol:g} ...")
            f_hil, wall_hil, cpu_hil = _ivp_per_period(params, voltages, rtol)
            err_hil = float(np.max(np.abs(f_hil - ref.clamp_force_n)) / peak)
            log(f"    {wall_hil:.2f} s wall, {cpu_hil:.2f} s CPU, error {err_hil:.2e} of peak")
            if err_hil <= err_rk4 or rtol <= ref_rtol:
                break
            rtol /= 10
        result["ivp_per_period_rtol"] = rtol
        result["ivp_per_period_wall_s"] = wall_hil
        result["ivp_per_period_cpu_s"] = cpu_hil
        result["ivp_per_period_rel_force_error"] = err_hil
        result["ivp_per_period_matches_rk4_accuracy"] = err_hil <= err_rk4
        result["speedup_vs_ivp_per_period"] = wall_hil / wall_rk4
        result["speedup_vs_ivp_per_period_cpu"] = cpu_hil / cpu_rk4
    return result


def run(args: argparse.Namespace) -> int:
    params = load_params(args.params)
    if args.repeats < 1:
        from firmware_model.errors import InputError
        raise InputError(f"--repeats: must be >= 1, got {args.repeats}")
    print("bench plant: Fig. 4 profile, BrakeCorner.advance(V, 1 ms) + sensors() x 600")
    r = measure(params, args.repeats, args.ref_rtol, not args.no_hil_baseline,
                log=lambda s: print(s, flush=True))
    b = r["ivp_baseline"]
    print(f"RK4 (numba), dt = {r['dt_s']:.3e} s ({r['steps_per_period']} steps/ms): "
          f"{r['rk4_wall_s_median'] * 1e3:.1f} ms wall for {r['sim_s']:.1f} s simulated "
          f"({r['rk4_us_per_period']:.1f} us per 1 ms period)")
    print(f"  real-time factor      {r['realtime_factor']:.0f} by wall time (best "
          f"{r['realtime_factor_best']:.0f}), {r['realtime_factor_cpu']:.0f} by CPU time   goal >= 50")
    print(f"  accuracy              max |F - F_ref| = {r['rk4_rel_force_error']:.2e} of the "
          f"{r['peak_clamp_force_n']:.0f} N peak (reference LSODA rtol {r['reference_rtol']:g})")
    print(f"solve_ivp LSODA at equal accuracy: rtol {b['rtol']:g}, {b['wall_s']:.2f} s wall, "
          f"{b['cpu_s']:.2f} s CPU, "
          f"error {b['rel_force_error']:.2e}"
          + ("" if r["ivp_baseline_matches_rk4_accuracy"] else " (NOT as accurate as RK4)"))
    print(f"  speed-up              {r['speedup_vs_ivp']:.0f} x by wall time, "
          f"{r['speedup_vs_ivp_cpu']:.0f} x by CPU time   goal >= 100")
    if "ivp_per_period_wall_s" in r:
        print(f"solve_ivp restarted every 1 ms (rtol {r['ivp_per_period_rtol']:g}"
              + ("" if r["ivp_per_period_matches_rk4_accuracy"] else ", NOT as accurate")
              + f"): {r['ivp_per_period_wall_s']:.2f} s wall, "
              f"{r['ivp_per_period_cpu_s']:.2f} s CPU, error "
              f"{r['ivp_per_period_rel_force_error']:.2e}; speed-up "
              f"{r['speedup_vs_ivp_per_period']:.0f} x wall, "
              f"{r['speedup_vs_ivp_per_period_cpu']:.0f} x CPU")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(r, indent=2) + "\n")
        print(f"wrote {args.json}")
    return 0
