"""Pacing: realtime schedule and its statistics on an injected clock."""

from __future__ import annotations

import pytest

from hil.clock import LockstepClock, PeriodStats, RealtimeClock


class FakeClock:
    def __init__(self) -> None:
        self.t = 0.0

    def now(self) -> float:
        return self.t

    def wait(self, deadline: float) -> None:
        self.t = max(self.t, deadline)


def test_realtime_clock_releases_on_schedule_and_counts_overruns():
    fake = FakeClock()
    clock = RealtimeClock(1e-3, now=fake.now, wait=fake.wait)
    clock.start(0.0)
    exec_s = {3: 1.5e-3}  # cycle 3 overruns its deadline

    def work(k: int) -> None:
        fake.t += exec_s.get(k, 0.1e-3)

    for _ in range(6):
        clock.run_cycle(work)
    stats = clock.stats.summary()
    assert stats["cycles"] == 6 and stats["overruns"] == 1
    # cycle 3 ends at 4.5 ms, so cycle 4 (released at 4 ms) starts 0.5 ms late
    assert stats["jitter_max_ms"] == pytest.approx(0.5, abs=1e-9)
    assert stats["latency_max_ms"] == pytest.approx(0.5, abs=1e-9)


def test_period_stats_percentiles():
    stats = PeriodStats(1e-3)
    t = 0.0
    for k in range(101):
        late = 0.1e-3 if k == 50 else 0.0
        stats.record(k * 1e-3, k * 1e-3 + late, k * 1e-3 + late + 1e-5)
        t += 1e-3
    s = stats.summary()
    assert s["jitter_p50_ms"] == pytest.approx(0.0, abs=1e-9)
    assert s["jitter_max_ms"] == pytest.approx(0.1, abs=1e-9)
    assert s["overruns"] == 0


def test_lockstep_clock_counts_cycles():
    clock = LockstepClock(1e-3)
    for _ in range(5):
        clock.advance()
    assert clock.cycle == 5 and clock.time_s == pytest.approx(5e-3)
