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


def test_overrun_cause_tells_a_late_wake_from_a_held_spin_and_from_long_work():
    from hil.clock import count_causes, overrun_cause

    T, spin = 1e-3, 3e-4
    # back from its sleep 1.2 ms late (due at 9.9997), then spun and worked normally
    late = overrun_cause(10.0, T, spin, (10.0009, 5.0), (10.00095, 5.00005), (10.00105, 5.00015))
    assert late["cause"] == "woke late" and abs(late["woke_late_ms"] - 1.2) < 1e-6
    assert abs(late["late_ms"] - 0.05) < 1e-6 and late["held_while_spinning_ms"] < 1e-6
    # spun on time, but for 1.1 ms of the spin the thread did not run (0.2 ms of CPU)
    held = overrun_cause(10.0, T, spin, (9.9997, 5.0), (10.001, 5.0002), (10.00103, 5.00023))
    assert held["cause"] == "held while spinning" and abs(held["held_while_spinning_ms"] - 1.1) < 1e-6
    assert held["woke_late_ms"] == 0.0
    # started on time, the work itself ran 1.2 ms of CPU
    slow = overrun_cause(10.0, T, spin, (9.9997, 5.0), (10.0, 5.0003), (10.0012, 5.0015))
    assert slow["cause"] == "long work" and abs(slow["work_cpu_ms"] - 1.2) < 1e-6
    # started on time, the work took 1.2 ms of wall time but 0.02 ms of CPU
    stolen = overrun_cause(10.0, T, spin, (9.9997, 5.0), (10.0, 5.0003), (10.0012, 5.00032))
    assert stolen["cause"] == "held during work" and abs(stolen["held_during_work_ms"] - 1.18) < 1e-6
    # a node that never spins (spin 0) is due back at the release itself
    nospin = overrun_cause(10.0, T, 0.0, None, (10.0011, 7.0), (10.00112, 7.00002))
    assert nospin["cause"] == "woke late" and abs(nospin["woke_late_ms"] - 1.1) < 1e-6
    assert count_causes([late, held, slow, stolen, nospin]) == {
        "woke late": 2, "held while spinning": 1, "held during work": 1, "long work": 1}


def test_a_realtime_runner_diagnoses_its_overruns_on_its_own_clocks():
    """A fake wall clock and CPU clock: cycle 2's work blocks 1.5 ms without CPU."""
    import threading

    from hil.nodes.base import NodeRunner

    class Clocks:
        wall = 100.0
        cpu = 1.0

    class Node:
        name, rx_ids, period_s, spin_s = "fake", (), 1e-3, 2e-4
        finished = False
        ticks = 0

        def tick(self, rx):
            self.ticks += 1
            if self.ticks == 3:
                Clocks.wall += 1.5e-3  # held: wall time passes, this thread does not run
            if self.ticks == 6:
                self.finished = True
            return []

        def stats(self):
            return {}

    class Bus:
        def recv(self, timeout=None):
            Clocks.wall += max(timeout or 0.0, 1e-6)  # waiting: wall time, no CPU
            return None

    def spin_cpu():
        return Clocks.cpu

    def now():
        Clocks.wall += 1e-6
        Clocks.cpu += 1e-6  # running code costs both
        return Clocks.wall

    runner = NodeRunner(Node(), Bus(), stop=threading.Event(), now=now, cpu_now=spin_cpu,
                        spin_s=2e-4, exit_when_finished=True)
    runner.run_realtime(t0_s=100.0)
    assert len(runner.overrun_causes) == 1
    diag = runner.overrun_causes[0]
    assert diag["cause"] == "held during work" and diag["held_during_work_ms"] > 1.4
    assert runner.stats()["timing"]["overrun_causes"]["held during work"] == 1
