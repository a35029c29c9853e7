"""The scenario registry: names, frozen dataclasses, command shapes."""

from __future__ import annotations

import dataclasses

import pytest

from firmware_model.errors import InputError
from hil.scenarios import SCENARIOS, Scenario, get_scenario

REQUIRED = {"paper-fig7", "step", "ramp", "sine", "release"}


def test_registry_holds_the_required_scenarios_keyed_by_name():
    assert REQUIRED <= set(SCENARIOS)
    for name, scenario in SCENARIOS.items():
        assert isinstance(scenario, Scenario) and scenario.name == name
        assert scenario.duration_s > 0 and scenario.description


def test_scenarios_are_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        SCENARIOS["step"].duration_s = 1.0  # type: ignore[misc]


def test_paper_fig7_is_zero_before_0_1_s_and_on_from_0_1_s():
    s = get_scenario("paper-fig7")
    assert s.request_n(0.0) == 0.0 and s.request_n(0.099) == 0.0
    assert s.request_n(100 / 1000) == 10_000.0 and s.request_n(0.599) == 10_000.0


def test_commands_are_nonnegative_and_fit_the_can_signal():
    for s in SCENARIOS.values():
        values = [s.request_n(k / 1000) for k in range(int(s.duration_s * 1000) + 1)]
        assert min(values) >= 0.0 and max(values) <= 50_000.0
        assert s.peak_n == pytest.approx(max(values), rel=1e-3)
        assert s.request_n(0.0) == 0.0  # every run starts with the brake open


def test_ramp_sine_and_release_shapes():
    assert get_scenario("ramp").request_n(0.175) == pytest.approx(10_000.0)
    sine = get_scenario("sine")
    assert sine.request_n(0.3 + 0.125) == pytest.approx(15_000.0)
    assert sine.request_n(0.3 + 0.375) == pytest.approx(5_000.0)
    release = get_scenario("release")
    assert release.request_n(0.299) == 15_000.0 and release.request_n(0.3) == 0.0


def test_unknown_scenario_is_one_line_input_error_listing_names():
    with pytest.raises(InputError) as err:
        get_scenario("nope")
    assert "nope" in str(err.value) and "paper-fig7" in str(err.value)
    assert "\n" not in str(err.value)
