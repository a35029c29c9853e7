"""The C ECU is bit-exact with the Python model on generated receive traffic: valid
frames of the three inputs with moving values, and episodes of corrupt bytes, wrong
DLCs, missing, repeated, late and babbled frames, unknown IDs, silences long enough
for every timeout, out-of-range values, driver status reports, a stuck force sensor
and power-on resets (firmware_model/ecu_c_check.py). Every cycle the transmitted
frames and the state (rx results, counters, status signals) must be identical."""

from __future__ import annotations

import random

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from firmware_model.ecu_c import c_ecu_unavailable

pytestmark = pytest.mark.skipif(c_ecu_unavailable() is not None, reason=str(c_ecu_unavailable()))

from firmware_model.ecu_c_check import (  # noqa: E402 (after the skip: it imports the C task)
    EPISODE_KINDS,
    Episode,
    compare_episodes,
    compare_random,
    random_episodes,
)
from firmware_model.ecu_config import EcuConfig  # noqa: E402

episodes = st.lists(
    st.builds(Episode, st.sampled_from(EPISODE_KINDS), st.integers(1, 80), st.integers(0, 2**32 - 1)),
    min_size=1, max_size=12)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(episodes=episodes, seed=st.integers(0, 2**32 - 1))
def test_generated_episodes_are_bit_exact(episodes: list[Episode], seed: int) -> None:
    result = compare_episodes(episodes, seed=seed)
    assert result.mismatches == 0, result.first


@settings(max_examples=10, deadline=None)
@given(episodes=episodes, seed=st.integers(0, 2**32 - 1),
       burst=st.integers(1, 8), recovery=st.integers(1, 40), status=st.integers(1, 20),
       window=st.integers(2, 16))
def test_other_calibrations_are_bit_exact(episodes: list[Episode], seed: int, burst: int, recovery: int,
                                          status: int, window: int) -> None:
    config = EcuConfig(rx_burst_frames=burst, fault_recovery_frames=recovery, status_period_cycles=status,
                       driver_watchdog_window_frames=window, degraded_hold_cycles=25,
                       force_timeout_cycles=2, request_timeout_cycles=15)
    result = compare_episodes(episodes, seed=seed, config=config)
    assert result.mismatches == 0, result.first


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_long_random_runs_are_bit_exact(seed: int) -> None:
    assert compare_random(2_000, seed) == 0


def test_the_traffic_reaches_every_state_and_every_check() -> None:
    """The generator is worth its cycles: the Python task passes every state and every
    receive check fires (so a C difference in any of them would show)."""
    from collections import Counter

    from firmware_model.com_contract import load_contract
    from firmware_model.ecu import EcuTask
    from firmware_model.ecu_c_check import Traffic
    from firmware_model.fuzzy_fixed import FixedFuzzyController
    from firmware_model.stiffness_table import default_table

    rng = random.Random(7)
    traffic = Traffic(load_contract(), default_table(), 7)
    task = EcuTask(FixedFuzzyController.load())
    seen: Counter[str] = Counter()
    for episode in random_episodes(rng, 6_000):
        for frames, reset in traffic.cycles(episode):
            if reset:
                task.reset()
            task.step(frames)
            seen[task.state.name] += 1
            for res in task.rx.values():
                for flag in ("e2e_error", "range_error", "rate_error", "timed_out"):
                    seen[flag] += bool(getattr(res, flag))
                seen["length_errors"] += res.length_errors
            seen["gradient"] = max(seen["gradient"], task.gradient_errors)
            seen["stiffness"] = max(seen["stiffness"], task.stiffness_errors)
            seen["latched"] += task.fault_latched
    for key in ("INIT", "READY", "ACTIVE", "DEGRADED", "FAULT", "e2e_error", "range_error", "rate_error",
                "timed_out", "length_errors", "stiffness", "latched"):
        assert seen[key] > 0, f"never: {key} ({dict(seen)})"


def test_a_different_c_calibration_is_seen() -> None:
    """The comparison can fail: the C task with another burst limit than the Python
    task differs on the same traffic."""
    from firmware_model.com_contract import load_contract
    from firmware_model.ecu import EcuTask
    from firmware_model.ecu_c import CEcuTask
    from firmware_model.ecu_c_check import Traffic
    from firmware_model.fuzzy_fixed import FixedFuzzyController
    from firmware_model.stiffness_table import default_table

    ctl = FixedFuzzyController.load()
    py, c = EcuTask(ctl), CEcuTask(ctl, EcuConfig(rx_burst_frames=1))
    traffic = Traffic(load_contract(), default_table(), 3)
    differing = 0
    for episode in [Episode("normal", 50, 1), Episode("babble", 40, 2), Episode("late", 40, 3)]:
        for frames, _reset in traffic.cycles(episode):
            differing += py.step(frames) != c.step(frames)
    assert differing > 0
