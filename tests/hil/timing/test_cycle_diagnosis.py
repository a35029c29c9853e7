"""CycleDiagnosis: the moments of a realtime task's cycles (fake clocks), and the
bench's control task that uses it with a fixed computation (real, short)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from hil.timing.clock import CAUSES, RealtimeClock
from hil.timing.diagnosis import LONG_WORK_CPU_S, CycleDiagnosis, diagnosed_sleep_then_spin

REPO = Path(__file__).resolve().parents[3]


class Clocks:
    def __init__(self) -> None:
        self.wall = 10.0
        self.cpu = 1.0

    def now(self) -> float:
        return self.wall


def _run(cycles: int, work_cpu_s: dict[int, float]) -> CycleDiagnosis:
    """A 1 ms task whose cycle k is charged ``work_cpu_s.get(k, 0.05 ms)`` of CPU (and as
    much wall time), sleeping until each release (no busy-wait)."""
    c = Clocks()
    diag = CycleDiagnosis(0.0, c.now, lambda: c.cpu)

    def wait(deadline_s: float) -> None:
        diag.waiting()
        if c.wall < deadline_s:
            diag.sleeping()
            c.wall = deadline_s

    def work(k: int) -> None:
        diag.work_started()
        spent = work_cpu_s.get(k, 5e-5)
        c.cpu += spent
        c.wall += spent
        diag.work_ended()

    clock = RealtimeClock(1e-3, now=c.now, wait=wait)
    clock.start(10.0)
    diag.begin()
    for _ in range(cycles):
        clock.run_cycle(work)
        diag.after_cycle(clock)
    return diag


def test_every_cycles_work_cpu_is_kept_and_the_long_ones_counted():
    diag = _run(100, {7: 0.4e-3, 8: 0.3e-3})
    s = diag.summary()
    assert len(diag.work_cpu_s) == 100 == s["work_cpu_cycles"]
    assert abs(s["work_cpu_p50_ms"] - 0.05) < 1e-9 and abs(s["work_cpu_max_ms"] - 0.4) < 1e-9
    assert s["work_cpu_cycles_over"] == 2 and s["work_cpu_over_ms"] == LONG_WORK_CPU_S * 1e3
    assert s["overruns_diagnosed"] == [] and sum(s["overrun_causes"].values()) == 0


def test_a_cycle_charged_more_cpu_than_its_period_is_diagnosed_as_long_work():
    diag = _run(10, {3: 1.3e-3})
    s = diag.summary()
    assert [d["cycle"] for d in s["overruns_diagnosed"]] == [3]
    assert s["overruns_diagnosed"][0]["cause"] == "long work"
    assert abs(s["overruns_diagnosed"][0]["work_cpu_ms"] - 1.3) < 1e-9
    assert set(s["overrun_causes"]) == set(CAUSES) and s["overrun_causes"]["long work"] == 1


def test_a_sleep_that_overshoots_the_deadline_is_not_a_busy_wait():
    """The diagnosed waiter: a sleep that ends 0.9 ms after the release leaves no spin
    entry (held while spinning: None) and the overrun is "slept late"."""
    c = Clocks()
    diag = CycleDiagnosis(3e-4, c.now, lambda: c.cpu)
    overshoot = {2}  # cycle 2's sleep ends 0.9 ms after its release

    def sleep(duration_s: float) -> None:
        c.wall += duration_s + (3e-4 + 0.9e-3 if clock.cycle in overshoot else 0.0)

    def work(_k: int) -> None:
        diag.work_started()
        c.cpu += 5e-5
        c.wall += 2e-4
        diag.work_ended()

    def now() -> float:
        c.wall += 1e-7  # a busy-wait ends
        return c.wall

    diag.now = now
    clock = RealtimeClock(1e-3, now=now, wait=diagnosed_sleep_then_spin(diag, sleep))
    clock.start(10.0)
    diag.begin()
    for _ in range(5):
        clock.run_cycle(work)
        diag.after_cycle(clock)
    (only,) = diag.causes
    assert only["cycle"] == 2 and only["cause"] == "slept late"
    assert only["held_while_spinning_ms"] is None and 1.19 < only["slept_late_ms"] < 1.21


def test_calibration_takes_the_fastest_trial(monkeypatch):
    """Fake CPU clock: a step costs 0.5 us, except in the first trial of each round of
    21, where it costs 0.25 us. 0.1 ms of work is then 400 steps (the fastest trial's
    rate), not 200 (the median's)."""
    import bench._timer_baseline as tb

    state = {"reads": 0, "steps": 0}

    def fixed_work(steps: int) -> int:
        state["steps"] = steps
        return 0

    def thread_time() -> float:
        n = state["reads"]
        state["reads"] += 1
        if n % 2 == 0:  # a trial starts
            return 0.0
        per_step_s = 0.25e-6 if (n // 2) % tb._CALIBRATION_TRIALS == 0 else 0.5e-6
        return per_step_s * state["steps"]

    monkeypatch.setattr(tb, "fixed_work", fixed_work)
    monkeypatch.setattr(tb.time, "thread_time", thread_time)
    assert tb.calibrate(1e-4) == 400
    assert tb.calibrate(0.0) == 0


def test_the_control_task_runs_a_calibrated_fixed_computation():
    from bench._timer_baseline import fixed_work, measure

    assert fixed_work(4) == 0 + 1 + 4 + 9  # the same arithmetic every call
    fig = measure(cycles=40, rt_priority=0, spin_s=3e-4, work_s=5e-5)
    assert fig["work_steps"] > 1 and fig["work_cpu_cycles"] == fig["cycles"]
    assert 0 < fig["work_cpu_p50_ms"] <= fig["work_cpu_p99_ms"] <= fig["work_cpu_max_ms"]
    assert sum(fig["overrun_causes"].values()) == len(fig["overruns_diagnosed"]) == min(
        fig["overruns"], 50)
    bare = measure(cycles=20, rt_priority=0, spin_s=3e-4)
    assert bare["work_steps"] == 0 and bare["cycles"] + bare["missed_releases"] == 20


def test_the_control_task_refuses_work_longer_than_its_period():
    proc = subprocess.run(
        [sys.executable, "-m", "bench._timer_baseline", "--cycles", "3",
         "--work-s", "0.002"], cwd=REPO, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "--work-s: 0.002: must be in [0, 0.001) s" in lines[0]


def test_the_summary_line_shows_the_work_cpu_only_where_it_was_measured():
    from hil.run.summary import work_text

    assert work_text({"overruns": 0}) == ""
    text = work_text(_run(100, {7: 0.4e-3}).summary())
    assert text == ", work CPU p50 0.050 p99 0.050 max 0.400 ms (1 cycles > 0.25 ms)"
