"""`emb-hil bench startup` runs end to end and reports its figures (no speed assertions)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def test_bench_startup_reports_every_command_against_the_baseline(tmp_path):
    js = tmp_path / "startup.json"
    proc = subprocess.run(
        [sys.executable, "-m", "hil.cli", "bench", "startup", "--repeat", "2", "--scenario",
         "step", "--duration", "0.02", "--json", str(js)],
        cwd=REPO, capture_output=True, text=True, timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    fig = json.loads(js.read_text())
    assert fig["repeat"] == 2 and fig["scenario"] == "step" and fig["duration_s"] == 0.02
    base = fig["baseline"]
    assert base["argv"][1:] == ["-c", "pass"]
    for name, goal in (("help", 0.3), ("run", 2.0)):
        f = fig[name]
        assert len(f["walls_s"]) == 2 and f["min_s"] <= f["median_s"] <= f["max_s"]
        assert f["median_over_baseline_s"] == f["median_s"] - base["median_s"]
        assert f["goal_s"] == goal and f["goal_met"] == (f["median_s"] <= goal)
    assert fig["help"]["argv"][-1] == "--help"
    assert fig["run"]["argv"][-6:] == ["run", "--scenario", "step", "--duration", "0.02",
                                       "--quiet"]
    for name in ("baseline", "help", "run"):
        assert any(line.startswith(name) for line in proc.stdout.splitlines()), proc.stdout


def test_bench_startup_refuses_a_bad_repeat_before_measuring(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "hil.cli", "bench", "startup", "--repeat", "0"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.strip() == "emb-hil: error: --repeat 0: must be in [1, 100]"
