"""The edges of a run: one cycle, the shortest run there is."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from hil.logs.reader import read_log


@pytest.mark.parametrize("bus", ["emb-mesh", "virtual"])
def test_a_one_cycle_run_completes_with_a_summary_and_no_metrics(tmp_path, bus):
    proc = subprocess.run(
        [sys.executable, "-m", "hil.cli", "run", "--duration", "0.001", "--bus", bus, "--quiet",
         "--json", "s.json", "--log", "r.asc", "--plot", "r.png"],
        cwd=tmp_path, capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    summary = json.loads((tmp_path / "s.json").read_text())
    assert summary["ok"] and summary["cycles_planned"] == summary["cycles_completed"] == 1
    assert summary["metrics"]["bus"] is None
    assert "no metrics for a run of 1 cycle" in summary["metrics"]["note"]
    assert "metrics: no metrics for a run of 1 cycle" in proc.stdout
    assert [f.arbitration_id for f in read_log(tmp_path / "r.asc").frames].count(0x0A0) == 1
    assert (tmp_path / "r.png").stat().st_size > 1000


def test_a_two_cycle_run_has_metrics(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "hil.cli", "run", "--duration", "0.002", "--quiet", "--json",
         "s.json"], cwd=tmp_path, capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stderr
    metrics = json.loads((tmp_path / "s.json").read_text())["metrics"]
    assert metrics["bus"] is not None and metrics["voltage_frames_equal_closed_loop"] is True
