"""`emb-hil fixedpoint report`: formats, observed ranges, saturation counts, error split."""

from __future__ import annotations

import json

import numpy as np
import pytest

from firmware_model.fuzzy_fixed import FixedFuzzyController
from hil.cli import main
from hil.sim.closed_loop import ForceErrorCycle, run_closed_loop
from hil.scenarios import get_scenario


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    path = tmp_path_factory.mktemp("fp") / "report.json"
    assert main(["fixedpoint", "report", "--scenario", "paper-fig7", "--json", str(path)]) == 0
    return json.loads(path.read_text())


def test_every_quantity_declares_format_range_observation_and_headroom(report):
    for name, q in report["quantities"].items():
        for key in ("q_format", "lsb", "min_raw", "max_raw", "observed_min_raw",
                    "observed_max_raw", "headroom_bits", "saturation_count", "overflow_count"):
            assert key in q, (name, key)
        assert q["min_raw"] <= q["observed_min_raw"] <= q["observed_max_raw"] <= q["max_raw"]
        assert q["overflow_count"] == 0
    assert report["quantities"]["voltage_raw"]["q_format"] == "Q15.0"
    assert report["quantities"]["voltage_raw"]["lsb"] == pytest.approx(0.01)


def test_saturation_count_matches_an_independent_count_over_the_same_run(report):
    ctrl = FixedFuzzyController.load()
    run = run_closed_loop(get_scenario("paper-fig7"), ForceErrorCycle(ctrl), controller_name="x")
    errors = run.force_error_raw
    expected = int(np.sum(np.abs(errors) > ctrl.table.input_max_raw))
    fe = report["quantities"]["force_error_raw"]
    assert expected > 0 and fe["saturation_count"] == expected
    assert fe["observed_max_raw_before_saturation"] == int(errors.max())
    assert report["cycles"] == len(errors)


def test_error_split_into_interpolation_and_rounding(report):
    e = report["error_vs_float_reference"]
    total, interp, rounding = e["total"], e["interpolation"], e["rounding"]
    assert total["max_abs_lsb"] <= 1.0
    assert total["max_abs_lsb"] <= interp["max_abs_lsb"] + rounding["max_abs_lsb"] + 1e-9
    assert 0 < interp["max_abs_lsb"] <= 0.25  # the design's interpolation budget
    assert rounding["max_abs_lsb"] <= 0.5 + 2 ** -8  # output rounding + entry rounding
    assert e["table_bytes"] == 4 * e["table_entries"]
    assert total["max_abs_v"] == pytest.approx(total["max_abs_lsb"] * 0.01)
