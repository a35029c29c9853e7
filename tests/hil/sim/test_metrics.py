"""Tracking metrics on trajectories whose values are known in closed form."""

from __future__ import annotations

import numpy as np
import pytest

from hil.sim.metrics import (iae_n_s, max_abs_voltage_v, overshoot_pct, rise_time_s, rmse_n,
                         settling_time_s, steady_state_error_n, tracking_metrics)

T = np.arange(1001) / 1000  # 0..1 s at 1 ms


def _step_and_first_order(tau=0.05, t0=0.1, level=1000.0):
    command = np.where(T >= t0, level, 0.0)
    force = np.where(T >= t0, level * (1 - np.exp(-(T - t0) / tau)), 0.0)
    return command, force


def test_iae_and_rmse_of_a_constant_error():
    command, force = np.full_like(T, 100.0), np.full_like(T, 90.0)
    assert iae_n_s(T, command, force) == pytest.approx(10.0 * 1.0)
    assert rmse_n(command, force) == pytest.approx(10.0)


def test_first_order_response_rise_settling_and_no_overshoot():
    command, force = _step_and_first_order()
    # 10-90 % of a first-order lag: tau ln 9 = 0.1099 s (1 ms sampling)
    assert rise_time_s(T, command, force) == pytest.approx(0.05 * np.log(9), abs=1.5e-3)
    # within 2 %: tau ln 50 = 0.1956 s after the step
    assert settling_time_s(T, command, force, 0.1) == pytest.approx(0.05 * np.log(50), abs=1.5e-3)
    assert overshoot_pct(command, force) == 0.0
    assert iae_n_s(T, command, force) == pytest.approx(1000 * 0.05, rel=0.02)


def test_overshoot_and_steady_state_error():
    command = np.full_like(T, 1000.0)
    force = np.full_like(T, 980.0)
    force[300] = 1050.0
    assert overshoot_pct(command, force) == pytest.approx(5.0)
    assert steady_state_error_n(command, force) == pytest.approx(20.0)


def test_never_settling_or_rising_gives_none():
    command = np.full_like(T, 1000.0)
    force = np.full_like(T, 500.0)
    assert settling_time_s(T, command, force, 0.0) is None
    assert rise_time_s(T, command, force) is None


def test_all_metrics_keys_and_voltage():
    command, force = _step_and_first_order()
    m = tracking_metrics(T, command, force, np.array([1.0, -23.5, 3.0]), 0.1)
    assert set(m) == {"iae_n_s", "rmse_n", "overshoot_pct", "rise_time_s", "settling_time_s",
                      "steady_state_error_n", "max_abs_voltage_v"}
    assert m["max_abs_voltage_v"] == max_abs_voltage_v(np.array([1.0, -23.5, 3.0])) == 23.5


def test_a_one_sample_run_integrates_to_zero():
    import numpy as np

    from hil.sim.metrics import iae_n_s

    assert iae_n_s(np.array([0.0]), np.array([1000.0]), np.array([0.0])) == 0.0
