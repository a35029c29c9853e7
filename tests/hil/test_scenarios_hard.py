"""The hard scenarios beside the five: names, shapes, one registry to find them all."""

from __future__ import annotations

import math

import pytest

from firmware_model.errors import InputError
from hil.scenarios import ALL_SCENARIOS, HARD_SCENARIOS, SCENARIOS, get_scenario


def test_the_five_are_unchanged_and_the_hard_ones_come_beside_them():
    assert list(SCENARIOS) == ["paper-fig7", "step", "ramp", "sine", "release"]
    assert set(HARD_SCENARIOS) == {"hold", "abs-8hz"}
    assert list(ALL_SCENARIOS) == [*SCENARIOS, *HARD_SCENARIOS]
    for name in ALL_SCENARIOS:
        assert get_scenario(name).name == name


def test_hold_is_10_kN_for_well_over_the_one_second_drift():
    hold = get_scenario("hold")
    assert hold.request_n(0.049) == 0.0 and hold.request_n(0.05) == 10_000.0
    assert hold.request_n(1.499) == 10_000.0 and hold.duration_s >= 1.45


def test_abs_modulates_8_kN_by_4_kN_at_8_hz_with_an_abs_rate():
    abs8 = get_scenario("abs-8hz")
    assert abs8.request_n(0.2) == 8_000.0
    assert abs8.request_n(0.3 + 1 / 32) == pytest.approx(12_000.0)   # a quarter period
    assert abs8.request_n(0.3 + 3 / 32) == pytest.approx(4_000.0)
    assert abs8.request_n(0.3 + 1 / 8) == pytest.approx(8_000.0, abs=1e-6)
    dt = 1e-6
    rate = (abs8.request_n(0.3 + dt) - abs8.request_n(0.3)) / dt
    assert rate == pytest.approx(2 * math.pi * 8 * 4_000.0, rel=1e-4)
    assert 5 <= abs8.frequency_hz <= 10


def test_unknown_scenario_lists_the_hard_ones_too():
    with pytest.raises(InputError) as err:
        get_scenario("abs")
    assert "abs-8hz" in str(err.value) and "paper-fig7" in str(err.value)
