"""The force sensor dies during a 10 kN hold: the full ECU brakes on the estimate and
keeps the request on the nominal and on perturbed brakes; bad arguments are exit 2."""

from __future__ import annotations

import json

import pytest

from hil.sim.sensor_loss import main, run_sensor_loss


@pytest.mark.parametrize("plant", ["nominal", "stiffness+30", "gap-50", "friction-x2"])
def test_a_hold_is_kept_on_the_estimate_after_the_sensor_dies(plant):
    row = run_sensor_loss(plant)
    assert row.estimated_from_s is not None and 0.4 < row.estimated_from_s <= 0.404  # +2 cycles
    assert row.fault_at_s is None and row.final_state == "DEGRADED"
    assert row.max_deviation_pct < 1.0


def test_a_pad_that_softens_after_the_loss_is_the_limit(capsys):
    row = run_sensor_loss("hot-pad")
    assert row.final_state == "DEGRADED" and row.max_deviation_pct > 10.0


def test_a_loss_outside_the_run_is_one_line_and_exit_2(capsys, tmp_path):
    assert main(["--loss-s", "5", "--json", str(tmp_path / "x.json")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--loss-s" in err[0]
    assert not (tmp_path / "x.json").exists()


def test_the_command_writes_a_row_per_plant(tmp_path, capsys):
    out = tmp_path / "loss.json"
    assert main(["--json", str(out)]) == 0
    rows = json.loads(out.read_text())
    assert {r["plant"] for r in rows} >= {"nominal", "hot-pad"} and len(rows) == 10
    assert "max |F - request|" in capsys.readouterr().out
