"""`emb-hil bench firmware` runs end to end, short, and reports every section's figures
(no speed assertions); a bad option is refused in one line before any work; the
cyclictest histogram is read as cyclictest writes it."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from bench._firmware_parts import PartFailed, parse_cyclictest
from firmware_model.ecu_c import c_ecu_unavailable

REPO = Path(__file__).resolve().parents[2]
NO_C = c_ecu_unavailable()
needs_c = pytest.mark.skipif(NO_C is not None, reason=f"C ECU unavailable: {NO_C}")


def _bench(*args: str, cwd: Path, timeout_s: float = 600) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "hil.cli", "bench", "firmware", *args],
                          check=False, cwd=cwd, capture_output=True, text=True, timeout=timeout_s)


@needs_c
def test_bench_firmware_short_run_reports_every_section(tmp_path):
    js, md = tmp_path / "firmware.json", tmp_path / "firmware.md"
    proc = _bench("--host-cycles", "300", "--random-cycles", "300", "--runs", "1",
                  "--realtime-duration", "0", "--no-target", "--json", str(js),
                  "--markdown", str(md), cwd=REPO)
    assert proc.returncode == 0, proc.stderr
    fig = json.loads(js.read_text())
    assert fig["failed_parts"] == []

    host = fig["host"]
    assert host["cycles"] == 300 and host["repeats"] == 3
    assert host["outputs_identical"] is True and host["differing_cycles"] == 0
    assert host["rx_frames"] >= 300 and host["tx_frames"] >= 300  # a voltage frame per cycle
    for kind in ("python", "c_wrapper", "c_loop"):
        walls = host["walls_ns"][kind]
        assert len(walls) == 3 and all(w > 0 for w in walls)
        assert host[f"{kind}_ns_per_cycle"] == min(walls) / 300
    assert host["python_over_c_loop"] == host["python_ns_per_cycle"] / host["c_loop_ns_per_cycle"]
    assert host["goal_met"] == (host["python_over_c_loop"] >= 50)

    rnd = fig["random"]
    assert rnd["cycles"] == 300 and rnd["mismatches"] == 0 and rnd["goal_met"] is True

    lock = fig["lockstep"]
    assert lock["runs"] == 1
    for impl in ("python", "c"):
        assert len(lock[impl]["loop_walls_s"]) == 1
        assert lock[impl]["loop_wall_s_median"] == lock[impl]["loop_walls_s"][0] > 0
    assert lock["voltage_frames_identical"] is True
    assert lock["voltage_frames_sha256"]["python"] == lock["voltage_frames_sha256"]["c"]

    assert fig["target"] == {"skipped": "--no-target"}
    assert fig["realtime"] == {"skipped": "--realtime-duration 0"}
    for section in ("host", "random", "lockstep", "target", "realtime"):
        assert any(line.startswith(section) for line in proc.stdout.splitlines()), proc.stdout

    table = md.read_text().splitlines()
    assert table[0].startswith("Figures by `emb-hil bench firmware --host-cycles 300")
    assert "| figure | value | baseline | ratio | goal | met |" in table
    assert any(row.startswith("| host: bare ecu_step in a C loop") for row in table)
    assert any(row.startswith("| target: skipped | --no-target |") for row in table)


def test_bench_firmware_refuses_zero_host_cycles_before_any_work(tmp_path):
    proc = _bench("--host-cycles", "0", "--json", str(tmp_path / "x.json"), cwd=tmp_path,
                  timeout_s=120)
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.strip() == "emb-hil: error: --host-cycles 0: must be >= 1"
    assert list(tmp_path.iterdir()) == []


CYCLICTEST_OUTPUT = """\
# /dev/cpu_dma_latency set to 0us
# Histogram
000000 000000
000017 000990
000899 000004
000900 000002
001999 000001
# Total: 000000997
# Min Latencies: 00008
# Avg Latencies: 00017
# Max Latencies: 02403
# Histogram Overflows: 00003
# Histogram Overflow at cycle number:
# Thread 0: 00010 00020 00030
"""


def test_cyclictest_late_wakeups_count_the_buckets_from_900_us_and_the_overflows():
    ct = parse_cyclictest(CYCLICTEST_OUTPUT)
    assert ct["wakeups_in_histogram"] == 997 and ct["latency_max_us"] == 2403
    assert ct["wakeups"] == 1000  # the histogram's and the 3 beyond it
    assert ct["late_wakeups_in_histogram"] == 3  # 900 us and 1999 us, not 899 us
    assert ct["histogram_overflows"] == 3
    assert ct["late_wakeups"] == 6 and ct["late_threshold_us"] == 900


def test_cyclictest_output_without_its_summary_is_a_failed_part():
    with pytest.raises(PartFailed, match="no histogram summary"):
        parse_cyclictest("000000 000001\n")
