"""bench._cycle_anatomy: a lockstep loop's cycles by kind, from its voltage frames' stamps."""

from __future__ import annotations

import pytest

from bench._cycle_anatomy import cycle_anatomy


def _stamps(plain_ms: float, request_ms: float, after_ms: float, cycles: int) -> list[float]:
    """Voltage stamps of ``cycles`` + 1 frames whose cycle k lasted by its kind."""
    t, out = 0.0, [0.0]
    for k in range(1, cycles + 1):
        t += (request_ms if k % 10 == 0 else after_ms if k % 10 == 1 else plain_ms) * 1e-3
        out.append(t)
    return out


def test_each_kind_of_cycle_gets_its_own_median_and_the_vcu_its_share():
    got = cycle_anatomy(_stamps(0.07, 0.22, 0.10, 2000))
    assert got is not None and got["cycles"] == 2000
    assert got["plain_median_ms"] == pytest.approx(0.07)
    assert got["request_median_ms"] == pytest.approx(0.22)
    assert got["after_request_median_ms"] == pytest.approx(0.10)
    assert got["vcu_share_ms"] == pytest.approx((0.15 + 0.03) / 10)


def test_a_stall_in_a_few_cycles_does_not_move_the_medians():
    stamps = _stamps(0.07, 0.22, 0.10, 2000)
    for k in (55, 56, 1003):  # a 3 ms stall of the machine in three plain cycles
        stamps[k:] = [t + 3e-3 for t in stamps[k:]]
    got = cycle_anatomy(stamps)
    assert got is not None and got["plain_median_ms"] == pytest.approx(0.07)


def test_alike_cycles_leave_the_vcu_no_share():
    got = cycle_anatomy(_stamps(0.05, 0.05, 0.05, 100))
    assert got is not None and got["vcu_share_ms"] == pytest.approx(0.0, abs=1e-12)


def test_too_few_cycles_give_none():
    assert cycle_anatomy(_stamps(0.07, 0.22, 0.10, 19)) is None
    assert cycle_anatomy([]) is None
