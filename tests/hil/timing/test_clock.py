"""Pacing: realtime schedule and its statistics on an injected clock."""

from __future__ import annotations

import pytest

from hil.timing.clock import LockstepClock, PeriodStats, RealtimeClock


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


def test_overrun_cause_tells_each_way_a_cycle_can_lose_its_time():
    from hil.timing.clock import count_causes, overrun_cause

    T, spin = 1e-3, 3e-4
    prev = (9.9990, 4.9, 0.5)  # the previous cycle ended well before the planned wake (9.9997)
    # back from its sleep 1.2 ms late, not runnable meanwhile (no run-queue wait)
    slept = overrun_cause(10.0, T, spin, prev, (10.0009, 5.0, 0.5), (10.00095, 5.00005, 0.5),
                          (10.00105, 5.00015, 0.5))
    assert slept["cause"] == "slept late" and abs(slept["slept_late_ms"] - 1.2) < 1e-6
    assert slept["runnable_not_run_ms"] == 0.0 and slept["previous_cycle_late_ms"] == 0.0
    assert abs(slept["late_ms"] - 0.05) < 1e-6 and slept["held_while_spinning_ms"] < 1e-6
    # as late, but 1.1 ms of it runnable, waiting for the CPU
    waited = overrun_cause(10.0, T, spin, prev, (10.0009, 5.0, 0.5011), (10.00095, 5.00005, 0.5011),
                           (10.00105, 5.00015, 0.5011))
    assert waited["cause"] == "runnable, not run" and abs(waited["runnable_not_run_ms"] - 1.1) < 1e-6
    assert abs(waited["slept_late_ms"] - 0.1) < 1e-6
    # 0.3 ms of queueing at a frame's wake-up before the sleep, then a timer 1.2 ms late:
    # counted from the last sleep's start, the queueing is not taken for a late wake
    frame_wait = overrun_cause(10.0, T, spin, prev, (10.0009, 5.0, 0.5003), (10.00095, 5.00005, 0.5003),
                               (10.00105, 5.00015, 0.5003), sleep_wait_s=0.5003)
    assert frame_wait["cause"] == "slept late" and abs(frame_wait["slept_late_ms"] - 1.2) < 1e-6
    assert frame_wait["runnable_not_run_ms"] == 0.0
    # the previous cycle ended 1.1 ms after this one's planned wake; no sleep, no spin
    carried = overrun_cause(10.0, T, spin, (10.0008, 5.0, 0.5), None, (10.00081, 5.00001, 0.5),
                            (10.00105, 5.00025, 0.5))
    assert carried["cause"] == "previous cycle late"
    assert abs(carried["previous_cycle_late_ms"] - 1.1) < 1e-6 and carried["slept_late_ms"] < 0.02
    assert carried["held_while_spinning_ms"] is None  # no busy-wait: nothing to measure
    # spun on time, but for 1.1 ms of the spin the thread did not run (0.2 ms of CPU)
    held = overrun_cause(10.0, T, spin, prev, (9.9997, 5.0, 0.5), (10.001, 5.0002, 0.5),
                         (10.00103, 5.00023, 0.5))
    assert held["cause"] == "held while spinning" and abs(held["held_while_spinning_ms"] - 1.1) < 1e-6
    # started on time, the work itself ran 1.2 ms of CPU
    slow = overrun_cause(10.0, T, spin, prev, (9.9997, 5.0, 0.5), (10.0, 5.0003, 0.5),
                         (10.0012, 5.0015, 0.5))
    assert slow["cause"] == "long work" and abs(slow["work_cpu_ms"] - 1.2) < 1e-6
    # started on time, the work took 1.2 ms of wall time but 0.02 ms of CPU
    stolen = overrun_cause(10.0, T, spin, prev, (9.9997, 5.0, 0.5), (10.0, 5.0003, 0.5),
                           (10.0012, 5.00032, 0.5))
    assert stolen["cause"] == "held during work" and abs(stolen["held_during_work_ms"] - 1.18) < 1e-6
    # a node that never spins (spin 0) is due back at the release itself; no wait known
    nospin = overrun_cause(10.0, T, 0.0, None, None, (10.0011, 7.0, None), (10.00112, 7.00002, None))
    assert nospin["cause"] == "slept late" and abs(nospin["slept_late_ms"] - 1.1) < 1e-6
    assert count_causes([slept, waited, carried, held, slow, stolen, nospin]) == {
        "previous cycle late": 1, "slept late": 2, "runnable, not run": 1,
        "held while spinning": 1, "held during work": 1, "long work": 1}


def test_a_realtime_runner_diagnoses_its_overruns_on_its_own_clocks():
    """Fake wall, CPU and run-queue clocks: cycle 2's work blocks 1.5 ms without CPU;
    cycle 4 waits 1.2 ms for the CPU after its timer. (Cycle 3 starts late but ends in
    time: not an overrun.)"""
    import threading

    from hil.nodes.base import NodeRunner

    class Clocks:
        wall = 100.0
        cpu = 1.0
        queued = 0.0

    class Node:
        name, rx_ids, period_s, spin_s = "fake", (), 1e-3, 2e-4
        finished = False
        ticks = 0

        def tick(self, rx):
            self.ticks += 1
            if self.ticks == 3:
                Clocks.wall += 1.5e-3  # held: wall time passes, this thread does not run
            if self.ticks == 7:
                self.finished = True
            return []

        def stats(self):
            return {}

    class Bus:
        def recv(self, timeout=None):
            Clocks.wall += max(timeout or 0.0, 1e-6)  # waiting: wall time, no CPU
            # cycle 4's sleep: its timer fires on time, then it waits 1.2 ms for the CPU
            if runner.clock is not None and runner.clock.cycle == 4 and not Bus.queued_once \
                    and timeout and Clocks.wall >= runner.clock.release_s(4) - 2e-4 - 1e-5:
                Bus.queued_once = True
                Clocks.wall += 1.2e-3  # runnable after its timer, but not run
                Clocks.queued += 1.2e-3
            return None

        queued_once = False

    def now():
        Clocks.wall += 1e-6
        Clocks.cpu += 1e-6  # running code costs both
        return Clocks.wall

    runner = NodeRunner(Node(), Bus(), stop=threading.Event(), now=now, cpu_now=lambda: Clocks.cpu,
                        run_queue_wait=lambda: Clocks.queued, spin_s=2e-4, exit_when_finished=True)
    runner.run_realtime(t0_s=100.0)
    by_cycle = {d["cycle"]: d for d in runner.overrun_causes}
    assert sorted(by_cycle) == [2, 4]
    work = by_cycle[2]
    assert work["cause"] == "held during work" and 1.49 < work["held_during_work_ms"] < 1.51
    assert work["slept_late_ms"] < 0.01 and work["held_while_spinning_ms"] < 0.2
    assert by_cycle[4]["cause"] == "runnable, not run"
    assert 1.19 < by_cycle[4]["runnable_not_run_ms"] < 1.21
    counts = runner.stats()["timing"]["overrun_causes"]
    assert counts["held during work"] == 1 and counts["runnable, not run"] == 1


def test_run_queue_wait_reads_this_threads_counter_and_never_goes_back(monkeypatch):
    import os
    import threading

    from hil.timing.clock import RunQueueWait

    values = []

    def worker():
        wait = RunQueueWait()
        try:
            values.append(wait())
            values.append(wait())
            native = threading.get_native_id()
            with open(f"/proc/self/task/{native}/schedstat") as f:
                values.append(int(f.read().split()[1]) * 1e-9)
            values.append(wait())
        finally:
            wait.close()

    t = threading.Thread(target=worker)
    t.start()
    t.join(10)
    first, second, direct, third = values
    assert first is not None and 0.0 <= first <= second <= direct <= third  # this thread's

    def refuse(*_args, **_kwargs):
        raise OSError(2, "No such file")

    monkeypatch.setattr(os, "open", refuse)
    assert RunQueueWait()() is None  # where the kernel does not tell


def test_period_stats_keep_a_cycle_in_a_few_bytes():
    """An hour at 1 kHz is 3.6 M cycles: each keeps its start and latency as two C
    doubles (a list of Python floats took about 66 bytes a cycle)."""
    import tracemalloc

    stats = PeriodStats(1e-3)
    tracemalloc.start()
    try:
        for k in range(20_000):
            stats.record(k * 1e-3, k * 1e-3 + 2e-6, k * 1e-3 + 5e-5)
        per_cycle_b = tracemalloc.get_traced_memory()[0] / 20_000
    finally:
        tracemalloc.stop()
    assert per_cycle_b < 20
    assert stats.summary()["cycles"] == 20_000
