"""`emb-hil sim`: metrics JSON, trajectory JSON, plot, bad input."""

from __future__ import annotations

import json

import pytest

from hil.cli import main

KEYS = {"iae_n_s", "rmse_n", "overshoot_pct", "rise_time_s", "settling_time_s",
        "steady_state_error_n", "max_abs_voltage_v"}


def test_sim_writes_metrics_json_and_plot(tmp_path, capsys):
    out, png = tmp_path / "run.json", tmp_path / "run.png"
    assert main(["sim", "--scenario", "paper-fig7", "--controller", "fuzzy-fixed",
                 "--json", str(out), "--plot", str(png)]) == 0
    printed = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    doc = json.loads(out.read_text())
    assert KEYS <= set(doc) and KEYS <= set(printed)
    assert doc["iae_n_s"] == printed["iae_n_s"] > 0
    assert len(doc["trajectory"]["t_s"]) == 601 and len(doc["trajectory"]["voltage_raw"]) == 600
    assert 0 < doc["max_abs_voltage_v"] <= 24.0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000


def test_sim_float_controller_and_other_rate(tmp_path, capsys):
    assert main(["sim", "--scenario", "step", "--controller", "fuzzy-float", "--rate-hz", "2000"]) == 0
    printed = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert printed["controller"] == "fuzzy-float" and printed["rate_hz"] == 2000


def _exit_code(argv):
    try:
        return main(argv)
    except SystemExit as exc:  # argparse usage errors
        return exc.code


@pytest.mark.parametrize("argv, message", [
    (["sim", "--scenario", "nope"], "invalid choice"),
    (["sim", "--rate-hz", "1234"], "multiple of 100 Hz"),
    (["sim", "--params", "/nonexistent/p.toml"], "p.toml"),
])
def test_sim_bad_input_is_one_line_exit_2(argv, message, capsys):
    assert _exit_code(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]
