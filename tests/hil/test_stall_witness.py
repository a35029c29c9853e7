"""The stall witness of `emb-hil bench hil`: it reports exactly the late wake-ups of its
grid, and overruns are matched to the stalls that overlap their cycle."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from hil.benchmarks._stall_witness import overruns_in_stalls, watch
from hil.benchmarks.hil import attribute_overruns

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
    releases = [10.0005, 10.0025, 9.999, 9.9975]
    assert overruns_in_stalls(releases, stalls, period, witness_period_s=5e-4) == [
        True, False, True, False]  # 9.9975: its cycle ended before the stall began
    assert overruns_in_stalls(releases, [], period) == [False] * 4


def test_attribute_overruns_counts_hits_and_the_chance_rate():
    witnesses = [{"stalls": [[10.0, 0.001]], "stall_count": 2, "duration_s": 10.0, "period_s": 5e-4},
                 {"stalls": [], "stall_count": 0, "duration_s": 10.0, "period_s": 5e-4}]
    out = attribute_overruns({"overrun_releases_s": [10.0004, 20.0]}, witnesses, 1e-3)
    assert out["logged"] == 2 and out["in_a_machine_stall"] == 1
    assert abs(out["chance_per_overrun"] - 0.2 * 2.5e-3) < 1e-12


def test_witness_process_pins_itself_and_prints_its_report():
    proc = subprocess.run(
        [sys.executable, "-m", "hil.benchmarks._stall_witness", "--cpu", "0", "--duration", "0.05"],
        cwd=REPO, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    fig = json.loads(proc.stdout)
    assert fig["cpu"] == 0 and fig["scheduler"] == "SCHED_OTHER"
    assert 1 <= fig["wakes"] <= 100 and fig["stall_count"] == len(fig["stalls"])
