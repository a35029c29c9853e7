"""hold_ripple_v: peak-to-peak voltage over the final 100 ms of every hold, the largest."""

from __future__ import annotations

import numpy as np
import pytest

from hil.sim.metrics import hold_ripple_v

T = 1e-3


def _grid(n):
    return np.arange(n + 1) * T


def test_ripple_is_measured_over_the_final_window_of_the_hold_only():
    t = _grid(400)
    command = np.where(t >= 0.1, 5_000.0, 0.0)
    volts = np.zeros(400)
    volts[100:250] = 20.0                       # the transient, before the final 100 ms
    volts[300:400] = np.where(np.arange(100) % 2, 3.2, 2.8)
    assert hold_ripple_v(t, command, volts) == pytest.approx(0.4)
    volts[299] = 9.0                            # just outside the window (t = 0.299 s)
    assert hold_ripple_v(t, command, volts) == pytest.approx(0.4)
    volts[300] = 9.0
    assert hold_ripple_v(t, command, volts) == pytest.approx(9.0 - 2.8)


def test_largest_over_holds_and_zero_holds_do_not_count():
    t = _grid(600)
    command = np.select([t < 0.1, t < 0.3, t < 0.5], [0.0, 8_000.0, 4_000.0], 0.0)
    volts = np.zeros(600)
    volts[250:300] = [1.0, 2.0] * 25            # 1 V p-p at the end of the 8 kN hold
    volts[450:500] = [0.0, 3.0] * 25            # 3 V p-p at the end of the 4 kN hold
    volts[550:600] = [-10.0, 10.0] * 25         # released (command 0): not a hold
    assert hold_ripple_v(t, command, volts) == pytest.approx(3.0)


def test_no_hold_long_enough_gives_none():
    t = _grid(300)
    ramp = np.minimum(t, 0.3) * 10_000.0        # always changing
    assert hold_ripple_v(t, ramp, np.ones(300)) is None
    short = np.where((t >= 0.1) & (t < 0.15), 1_000.0, 0.0)   # a 50 ms hold
    assert hold_ripple_v(t, short, np.ones(300)) is None
