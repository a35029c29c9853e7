"""The estimator on the closed loop: once an application has given it a slope, it follows
the true force within a few per cent, and after a sensor loss the spindle alone keeps it
there, on the nominal and on perturbed brakes."""

from __future__ import annotations

import pytest

from hil.sim.estimator_check import check_run, main


@pytest.mark.parametrize("plant", ["nominal", "stiffness-30", "gap+50", "friction-x2"])
def test_the_estimate_follows_the_true_force_before_and_after_the_loss(plant):
    row = check_run("sine", plant)  # 10 +- 5 kN: the learned slope carries over 10 kN
    assert row.samples > 100
    assert row.tracking_pct is not None and row.tracking_pct < 1.0
    assert row.after_loss_pct is not None and row.after_loss_pct < 1.0


def test_the_nominal_calibration_alone_misses_a_moved_contact_point():
    # before the first slope of an application the estimate is the calibration's: a
    # brake with half the pad gap is far off (the reason to learn the contact point)
    row = check_run("step", "gap-50")
    assert row.unlearned_pct is not None and row.unlearned_pct > 20.0
    assert row.tracking_pct is not None and row.tracking_pct < 1.0


def test_a_pad_that_softens_after_the_loss_is_not_seen_by_the_spindle():
    # hot-pad: the stiffness falls 20 % from 0.3 s to 1.3 s; the loss at 0.9 s leaves
    # the estimator with the stiffness of 0.9 s (docs: the limit of a position estimate)
    row = check_run("hold", "hot-pad")
    assert row.after_loss_pct is not None and 5.0 < row.after_loss_pct < 20.0


def test_the_command_writes_every_row(tmp_path, capsys):
    out = tmp_path / "est.json"
    assert main(["--json", str(out)]) == 0
    import json

    rows = json.loads(out.read_text())
    assert len(rows) == len({(r["scenario"], r["plant"]) for r in rows}) >= 70
    assert "after loss" in capsys.readouterr().out
