"""`emb-hil openloop` as a real subprocess: JSON keys, PNG, bad --params -> exit 2."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

EMB_HIL = Path(sys.executable).with_name("emb-hil")
REQUIRED = {"gap_closed_s", "gap_reopened_s", "final_spindle_m", "peak_clamp_force_n",
            "sim_s", "wall_s", "realtime_factor"}


def _run(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([str(EMB_HIL), *args], cwd=cwd, capture_output=True, text=True,
                          timeout=240)


@pytest.fixture(scope="module")
def fig4_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("openloop")
    proc = _run("openloop", "--profile", "paper-fig4", "--json", "fig4.json", "--plot",
                "fig4.png", cwd=out)
    return proc, out


def test_openloop_writes_json_with_the_figures(fig4_run):
    proc, out = fig4_run
    assert proc.returncode == 0, proc.stderr
    data = json.loads((out / "fig4.json").read_text())
    assert REQUIRED <= set(data)
    assert abs(data["gap_closed_s"] - 0.08) < 5e-3
    assert data["sim_s"] == pytest.approx(0.6)
    assert data["realtime_factor"] == pytest.approx(data["sim_s"] / data["wall_s"])
    assert "gap closed" in proc.stdout


def test_openloop_writes_a_png(fig4_run):
    _, out = fig4_run
    png = (out / "fig4.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(png) > 30_000


@pytest.mark.parametrize("content, needle", [
    ("[motor]\nresistance_ohm = 1.0\n", "missing"),
    ("not = = toml", "malformed TOML"),
])
def test_bad_params_file_is_one_line_exit_2(tmp_path, content, needle):
    bad = tmp_path / "bad.toml"
    bad.write_text(content)
    proc = _run("openloop", "--params", str(bad), cwd=tmp_path)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert "bad.toml" in lines[0] and needle in lines[0]
    assert "Traceback" not in proc.stderr


def test_missing_params_file_is_exit_2(tmp_path):
    proc = _run("openloop", "--params", str(tmp_path / "absent.toml"), cwd=tmp_path)
    assert proc.returncode == 2
    assert len(proc.stderr.strip().splitlines()) == 1
    assert "absent.toml" in proc.stderr


def test_help_explains_profiles(tmp_path):
    proc = _run("openloop", "--help", cwd=tmp_path)
    assert proc.returncode == 0
    assert "paper-fig4" in proc.stdout and "--params" in proc.stdout
