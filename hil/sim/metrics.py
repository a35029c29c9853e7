"""Tracking metrics of a closed-loop run (what `emb-hil sim --json` reports).

Inputs are the samples of one run at t_k = k T (k = 0..n): the scenario's command
r_k (N, the continuous command, not the 10 ms VCU samples), the true clamp force F_k
(N, before CAN quantisation) and the voltage commands of cycles 0..n-1 (V). Reference
times come from the scenario: ``start_s`` (the command first leaves 0) and
``settle_from_s`` (its last change of shape). r_peak = max_k r_k.

Definitions (each function's docstring repeats its own):

* ``iae_n_s``: integral of |r - F| over the run, N s (rectangle rule, step T).
* ``rmse_n``: root mean square of r - F over all samples, N.
* ``overshoot_pct``: max(0, max_k F_k - r_peak) / r_peak * 100.
* ``rise_time_s``: t(F first >= 90 % r_peak) - t(F first >= 10 % r_peak), s; None if
  F never reaches 90 %. For the paper's step it includes no dead time before 10 %:
  the air gap shows in ``iae_n_s`` instead.
* ``settling_time_s``: time from ``settle_from_s`` until |r - F| stays within 2 % of
  r_peak to the end of the run, s; None if it is outside that band at the end.
* ``steady_state_error_n``: mean of r - F over the last 10 % of the run, N
  (positive: the force stays below the command).
* ``max_abs_voltage_v``: largest |voltage command| of the run, V.

One more, reported by ``emb-hil compare`` (not in ``tracking_metrics``):

* ``hold_ripple_v``: the voltage ripple at hold, V peak to peak: for every hold (a run
  of samples with the same command r > 0 lasting at least ``HOLD_WINDOW_S``), max - min
  of the voltage commands of the cycles in its final ``HOLD_WINDOW_S`` (100 ms); the
  largest over the holds; None when the run has no such hold.
"""

from __future__ import annotations

import math

import numpy as np

SETTLING_BAND = 0.02
STEADY_STATE_FRACTION = 0.10
HOLD_WINDOW_S = 0.100


def iae_n_s(t_s: np.ndarray, command_n: np.ndarray, force_n: np.ndarray) -> float:
    """Integral of |r - F| dt over the run, N s (rectangle rule with the sample step;
    0 for a run of one sample, which spans no time)."""
    if len(t_s) < 2:
        return 0.0
    dt = float(t_s[1] - t_s[0])
    return float(np.sum(np.abs(command_n[:-1] - force_n[:-1])) * dt)


def rmse_n(command_n: np.ndarray, force_n: np.ndarray) -> float:
    """Root mean square of r - F over all samples, N."""
    return float(np.sqrt(np.mean((command_n - force_n) ** 2)))


def overshoot_pct(command_n: np.ndarray, force_n: np.ndarray) -> float:
    """max(0, max F - r_peak) / r_peak * 100 (0 for a zero command)."""
    peak = float(np.max(command_n))
    if peak <= 0.0:
        return 0.0
    return max(0.0, float(np.max(force_n)) - peak) / peak * 100.0


def rise_time_s(t_s: np.ndarray, command_n: np.ndarray, force_n: np.ndarray) -> float | None:
    """t(F >= 90 % r_peak) - t(F >= 10 % r_peak), first crossings, s; None if never 90 %."""
    peak = float(np.max(command_n))
    if peak <= 0.0:
        return None
    above10 = np.nonzero(force_n >= 0.1 * peak)[0]
    above90 = np.nonzero(force_n >= 0.9 * peak)[0]
    if len(above90) == 0:
        return None
    return float(t_s[above90[0]] - t_s[above10[0]])


def settling_time_s(t_s: np.ndarray, command_n: np.ndarray, force_n: np.ndarray,
                    settle_from_s: float) -> float | None:
    """Time from ``settle_from_s`` until |r - F| <= 2 % r_peak for good, s (None: never)."""
    peak = float(np.max(command_n))
    band = SETTLING_BAND * peak
    outside = np.nonzero(np.abs(command_n - force_n) > band)[0]
    if len(outside) == 0:
        return 0.0
    last = outside[-1]
    if last == len(t_s) - 1:
        return None
    return max(0.0, float(t_s[last + 1]) - settle_from_s)


def steady_state_error_n(command_n: np.ndarray, force_n: np.ndarray) -> float:
    """Mean of r - F over the last 10 % of the samples, N."""
    start = int(math.floor(len(force_n) * (1.0 - STEADY_STATE_FRACTION)))
    return float(np.mean(command_n[start:] - force_n[start:]))


def max_abs_voltage_v(voltage_v: np.ndarray) -> float:
    """Largest |voltage command| of the run, V."""
    return float(np.max(np.abs(voltage_v))) if len(voltage_v) else 0.0


def hold_ripple_v(t_s: np.ndarray, command_n: np.ndarray, voltage_v: np.ndarray,
                  window_s: float = HOLD_WINDOW_S) -> float | None:
    """Largest peak-to-peak voltage (V) over the final ``window_s`` (s) of a hold.

    A hold: a maximal run of samples k with command_n[k] equal and > 0 spanning at least
    ``window_s``; its final window holds the cycles k with t_last - window_s < t_k <=
    t_last (voltage_v[k] is the command of cycle k, held over [t_k, t_k + T); the last
    sample of a run has no cycle). None when no hold spans the window."""
    n_cycles = len(voltage_v)
    best: float | None = None
    start = 0
    for k in range(1, len(command_n) + 1):
        if k < len(command_n) and command_n[k] == command_n[start]:
            continue
        last = min(k - 1, n_cycles - 1)
        if command_n[start] > 0.0 and t_s[last] - t_s[start] >= window_s - 1e-12:
            window = (t_s > t_s[last] - window_s + 1e-12) & (np.arange(len(t_s)) <= last)
            volts = voltage_v[window[:n_cycles]]
            ripple = float(np.max(volts) - np.min(volts))
            best = ripple if best is None else max(best, ripple)
        start = k
    return best


def tracking_metrics(t_s: np.ndarray, command_n: np.ndarray, force_n: np.ndarray,
                     voltage_v: np.ndarray, settle_from_s: float) -> dict[str, float | None]:
    """All seven metrics as a JSON-ready dict (keys as in the module docstring)."""
    return {
        "iae_n_s": iae_n_s(t_s, command_n, force_n),
        "rmse_n": rmse_n(command_n, force_n),
        "overshoot_pct": overshoot_pct(command_n, force_n),
        "rise_time_s": rise_time_s(t_s, command_n, force_n),
        "settling_time_s": settling_time_s(t_s, command_n, force_n, settle_from_s),
        "steady_state_error_n": steady_state_error_n(command_n, force_n),
        "max_abs_voltage_v": max_abs_voltage_v(voltage_v),
    }
