"""`emb-hil bench hil` runs end to end and reports its figures (no speed assertions)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def test_bench_hil_reports_round_trip_and_lockstep_figures(tmp_path):
    """The realtime part is the realtime `emb-hil run` (tested in test_run.py); skipped
    here (--realtime-duration 0) to keep the suite short."""
    js = tmp_path / "bench.json"
    proc = subprocess.run(
        [sys.executable, "-m", "hil.cli", "bench", "hil", "--scenario", "step", "--duration", "0.1",
         "--realtime-duration", "0", "--pings", "50", "--json", str(js)],
        cwd=REPO, capture_output=True, text=True, timeout=180,
    )
    assert proc.returncode == 0, proc.stderr
    fig = json.loads(js.read_text())
    rtt = fig["bare_round_trip"]
    assert rtt["before"]["count"] == 50 and rtt["with_2_listeners"]["clients"] == 4
    lock = fig["lockstep"]
    assert lock["cycles"] == 100 and lock["cycle_ms"] > 0
    assert lock["cycle_over_round_trip"] == lock["cycle_ms"] / rtt["median_ms"]
    # like for like: the baseline is placed and waits as the loop's corner and ECU do
    if lock["placement"]:
        alike = rtt["placed_alike"]
        assert rtt["median_ms"] == alike["median_ms"]
        for run in (alike["before"], alike["after"]):  # the echo's figures: its own stats
            assert run["cpus"] == lock["placement"]["plant"]
            assert run["echo_cpus"] == lock["placement"]["ecu"]
            assert run["spin_s"] == run["echo_spin_s"] == lock["spin_s"]["plant"] \
                == lock["spin_s"]["ecu"]
        if lock["spin_s"]["plant"]:  # split: the one-CPU blocking round trip beside it
            one = rtt["one_cpu_blocking"]
            assert one["spin_s"] == one["echo_spin_s"] == 0.0
            assert one["cpus"] == one["echo_cpus"] == lock["placement"]["plant"]
    else:
        assert rtt["median_ms"] == rtt["free_median_ms"]
    assert lock["cycle_over_free_round_trip"] == lock["cycle_ms"] / rtt["free_median_ms"]
    floor = lock["floor"]  # null nodes, placed and waiting as the loop's (their own stats)
    assert floor["cycle_ms"] > 0 and floor["over_round_trip"] == floor["cycle_ms"] / rtt["median_ms"]
    assert floor["cycle_over_floor"] == lock["cycle_ms"] / floor["cycle_ms"]
    for role in ("plant", "ecu", "vcu"):
        assert floor["nodes"][role]["cpus"] == lock["placement"].get(role, "any")
        assert floor["nodes"][role]["lockstep_spin_s"] == lock["spin_s"][role]
    assert "the loop's floor: null nodes" in proc.stdout
    for loop in (lock, floor):  # cycle by cycle, from the voltage frames' stamps
        kinds = loop["anatomy"]
        # send stamps (emb-mesh): a napping recorder's batched receive stamps would give
        # a plain median of 0 (most frames of a batch stamped alike)
        assert kinds["cycles"] == 99 and kinds["plain_median_ms"] > 0
        assert kinds["plain_over_round_trip"] == kinds["plain_median_ms"] / rtt["median_ms"]
        assert kinds["plain_median_ms"] <= loop["cycle_ms"] * 1.5  # a cycle, not a sum of them
    assert "cycle by cycle (the voltage frames' stamps" in proc.stdout
    assert fig["buses"]["remote"]["lockstep"]["placement"] == {}  # relayed: not paired
    assert "realtime" not in fig
    assert fig["buses"]["emb-mesh"]["lockstep"] == lock  # the goal: judged on the default bus
    assert set(fig["buses"]) == {"emb-mesh", "remote"} and fig["voltage_frames_identical_across_buses"]
    assert "x its bare round trip" in proc.stdout


def test_timer_baseline_runs_the_nodes_clock_for_its_cycles():
    from bench._timer_baseline import measure

    fig = measure(cycles=50, rt_priority=0, spin_s=3e-4)
    assert fig["cycles"] + fig["missed_releases"] >= 50 and fig["scheduler"] == "SCHED_OTHER"
    assert 0 <= fig["jitter_p50_ms"] <= fig["jitter_p99_ms"] <= fig["jitter_max_ms"]


def test_bench_hil_refuses_control_work_longer_than_the_period():
    proc = subprocess.run(
        [sys.executable, "-m", "hil.cli", "bench", "hil", "--control-work", "0.002"],
        cwd=REPO, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "--control-work 0.002: must be in [0, 0.001) s" in lines[0]


def test_node_work_runs_every_cycle_of_the_three_nodes():
    """The bound's work is timed over a loop that really runs (it raises if the ECU
    stops short of the cycles, e.g. when the VCU's clock frame is not fed)."""
    from bench.hil import node_compute_ms

    work = node_compute_ms("step", cycles=60)
    assert work["ecu_cycles"] == 60
    assert work["ecu"] > 0 and work["plant"] > 0 and work["vcu"] > 0
    assert work["total"] == work["ecu"] + work["plant"] + work["vcu"]
