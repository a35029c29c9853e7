"""The stall witness of `emb-hil bench hil`: it reports exactly the late wake-ups of its
grid, and overruns are matched to the stalls that overlap their cycle."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from bench._stall_witness import account, overruns_in_stalls, stall_summary, watch
from hil.timing.placement import available_cpus

REPO = Path(__file__).resolve().parents[2]


class SteppedClock:
    """A clock that sleeps exactly as asked, except one sleep that lasts ``stall_s``
    longer (the CPU held by someone else)."""

    def __init__(self, stall_at_s: float, stall_s: float) -> None:
        self.t = 100.0
        self.stall_at_s = stall_at_s
        self.stall_s = stall_s
        self.stalled = False

    def now(self) -> float:
        return self.t

    def sleep(self, dt: float) -> None:
        self.t += dt
        if not self.stalled and self.t >= self.stall_at_s:
            self.stalled = True
            self.t += self.stall_s


def test_watch_reports_one_stall_with_its_first_missed_grid_time_and_length():
    clock = SteppedClock(stall_at_s=100.0 + 0.01 + 0.0102, stall_s=1.3e-3)
    fig = watch(0.05, period_s=5e-4, threshold_s=3e-4, now=clock.now, sleep=clock.sleep)
    assert fig["stall_count"] == 1
    (start, length), = fig["stalls"]
    t0 = fig["start_s"]
    assert abs(start - (t0 + 0.0105)) < 1e-9  # the first grid time inside the stall
    assert abs(length - 1.3e-3) < 1e-9  # the sleep to 0.0105 s ended 1.3 ms late
    # the two grid times swallowed by the stall are not counted as wake-ups
    assert fig["wakes"] == 100 - 2
    assert abs(fig["worst_late_s"] - 1.3e-3) < 1e-9


def test_watch_without_stall_reports_none():
    clock = SteppedClock(stall_at_s=1e9, stall_s=0.0)
    fig = watch(0.01, period_s=5e-4, threshold_s=3e-4, now=clock.now, sleep=clock.sleep)
    assert fig["stall_count"] == 0 and fig["stalls"] == [] and fig["wakes"] == 20


def test_an_overrun_counts_only_when_a_stall_overlaps_its_cycle():
    period = 1e-3
    stalls = [[10.0000, 0.0012]]  # the CPU was gone from (at most) 9.9995 to 10.0012
    releases = [10.0005, 10.0025, 9.999, 9.9975, 9.9980]
    # 10.0025: released after the stall ended; 9.9975: its cycle ended (9.9985) before
    # the stall began; 9.9980: its cycle [9.998, 9.999] ends before 9.9995 as well
    assert overruns_in_stalls(releases, stalls, period, witness_period_s=5e-4) == [
        True, False, True, False, False]
    # a stall that ended before the release cannot make that cycle overrun
    assert overruns_in_stalls([10.0], [[9.9993, 4e-4]], period, witness_period_s=5e-4) == [False]
    assert overruns_in_stalls(releases, [], period) == [False] * 5


def _report(cpu: int, stalls: list, scheduler: str = "SCHED_FIFO 60") -> dict:
    return {"cpu": cpu, "scheduler": scheduler, "start_s": 0.0, "duration_s": 100.0,
            "period_s": 5e-4, "stall_count": len(stalls), "worst_late_s": 0.001,
            "stalls": stalls}


def test_account_counts_hits_coverage_and_the_chance_of_a_match():
    reports = [_report(0, [[10.0, 0.001], [50.0, 0.002]]), _report(1, [])]
    out = account({"overrun_releases_s": [10.0004, 20.0, 150.0]}, reports, 1e-3)
    assert out["attributable"] and out["logged"] == 3 and out["not_covered"] == 1
    assert out["in_a_machine_stall"] == 1
    # each stall's window (T + witness period + its length) over the 100 s watched
    assert abs(out["chance_per_overrun"] - ((1e-3 + 5e-4 + 1e-3) + (1e-3 + 5e-4 + 2e-3)) / 100) < 1e-12


def test_account_refuses_witnesses_that_are_not_realtime_or_absent():
    releases = {"overrun_releases_s": [10.0004]}
    out = account(releases, [_report(0, [[10.0, 0.001]], scheduler="SCHED_OTHER")], 1e-3)
    assert not out["attributable"] and "not SCHED_FIFO" in out["why"] and out["logged"] == 1
    assert not account(releases, [], 1e-3)["attributable"]


def test_a_failing_witness_is_reported_not_raised():
    from bench._stall_witness import Witnesses

    w = Witnesses(0.05, 0, [4096])  # a CPU this machine does not have: exits 2
    try:
        assert w.collect() == [] and "stall witness failed" in w.error and "--cpu 4096" in w.error
    finally:
        w.stop()


def test_witness_process_pins_itself_and_prints_its_report():
    cpu = available_cpus()[-1]
    proc = subprocess.run(
        [sys.executable, "-m", "bench._stall_witness", "--cpu", str(cpu),
         "--duration", "0.05"], cwd=REPO, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    fig = json.loads(proc.stdout)
    assert fig["cpu"] == cpu and fig["affinity"] == [cpu] and fig["scheduler"] == "SCHED_OTHER"
    assert 1 <= fig["wakes"] <= round(0.05 / fig["period_s"])
    assert fig["stall_count"] == len(fig["stalls"])


def test_report_lines_show_the_witnesses_account():
    from bench.hil import report_lines

    timing = {"jitter_p50_ms": 0.001, "jitter_p99_ms": 0.01, "jitter_max_ms": 2.0, "overruns": 2,
              "overrun_releases_s": [10.0004, 70.0], "missed_releases": 0, "cycles": 60000}
    reports = [_report(0, [[10.0, 0.001]]), _report(1, [])]
    acc = account(timing, reports, 1e-3)
    fig = {"bus": "emb-mesh", "scenario": "sine", "buses": {}, "node_compute_ms_per_cycle": {},
           "realtime_timer_baseline": {**timing, "scheduler": "SCHED_FIFO 50", "work_s": 7.5e-5,
                                       "machine_stalls": stall_summary(reports),
                                       "overruns_in_machine_stalls": acc, "witness_error": None},
           "realtime": {"duration_s": 60.0, "scheduler": "SCHED_FIFO 50", "ecu": timing,
                        "goal_met": False, "ecu_overruns_with_a_corner_overrun_within_5_ms": 0,
                        "machine_stalls": stall_summary(reports), "witness_error": None,
                        "ecu_overruns_in_machine_stalls": acc,
                        "plant_overruns_in_machine_stalls": account({}, reports, 1e-3),
                        "vs_closed_loop": {"voltage_frames_differing": 0, "first_differing_cycle": None,
                                           "max_abs_voltage_diff_v": 0, "max_abs_force_diff_n": 0,
                                           "within_tolerance": True},
                        "fault_episodes": 0, "error": None}}
    text = "\n".join(report_lines(fig))
    assert "CPU 0 1 (0.0/s, worst 1.00 ms), CPU 1 0" in text
    assert "ECU overruns inside a machine stall: 1 of 2 logged" in text
    assert "timer overruns inside a machine stall: 1 of 2 logged" in text
    assert "corner overruns inside a machine stall: 0 of 0 logged" in text
    assert "control, a 1 kHz task with no bus, fixed work of 0.075 ms CPU" in text
