"""The stiffness curve is data for the C ECU, not compiled in: with the table of another
brake (plant.calibration on a modified parameter file: another pad gap and stiffness)
or a hand-made one (other origin, spacing and slope), the C ECU stays bit-exact with
the Python model; and the table it is given is the one it uses."""

from __future__ import annotations

import random
from pathlib import Path

import pytest

from firmware_model.ecu_c import c_ecu_unavailable

pytestmark = pytest.mark.skipif(c_ecu_unavailable() is not None, reason=str(c_ecu_unavailable()))

from firmware_model.com_contract import EcuState, load_contract  # noqa: E402
from firmware_model.ecu import EcuTask  # noqa: E402
from firmware_model.ecu_c import CEcuTask  # noqa: E402
from firmware_model.ecu_c_check import Episode, Traffic, compare_episodes, random_episodes  # noqa: E402
from firmware_model.fuzzy_fixed import FixedFuzzyController  # noqa: E402
from firmware_model.stiffness_table import StiffnessTable, check_table, default_table  # noqa: E402

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def other_brake(tmp_path_factory: pytest.TempPathFactory) -> StiffnessTable:
    from plant.calibration import table_for_params

    text = (REPO / "plant" / "data" / "emb_default.toml").read_text()
    assert "pad_gap_m = 0.37e-3" in text and "pad_n_per_m = 1.2e8" in text
    params = tmp_path_factory.mktemp("brake") / "other_brake.toml"
    params.write_text(text.replace("pad_gap_m = 0.37e-3", "pad_gap_m = 0.25e-3")
                      .replace("pad_n_per_m = 1.2e8", "pad_n_per_m = 0.9e8"))
    table = table_for_params(params)
    default = default_table()
    assert (table.origin_raw, table.values) != (default.origin_raw, default.values)
    return table


def hand_made() -> StiffnessTable:
    """Origin -2000 raw, breakpoints every 8 raw, a stiffening curve up to 50 kN."""
    values, f, k = [0], 0, 20
    while f < 50_000:
        f = min(50_000, f + k)
        k += 3
        values.append(f)
    table = StiffnessTable(-2_000, 3, tuple(values), "hand-made")
    check_table(table, "hand-made")
    return table


@pytest.mark.parametrize("which", ["other_brake", "hand_made"])
def test_another_table_is_bit_exact(which: str, request: pytest.FixtureRequest) -> None:
    table = request.getfixturevalue("other_brake") if which == "other_brake" else hand_made()
    rng = random.Random(11)
    result = compare_episodes(random_episodes(rng, 3_000), seed=11, stiffness=table)
    assert result.mismatches == 0, result.first


def test_the_given_table_is_the_one_used(other_brake: StiffnessTable) -> None:
    """Traffic consistent with the other brake keeps both tasks ACTIVE with that table;
    a C task left on the packaged table sees the same traffic differently."""
    ctl = FixedFuzzyController.load()
    py = EcuTask(ctl, stiffness=other_brake)
    c_same, c_default = CEcuTask(ctl, stiffness=other_brake), CEcuTask(ctl)
    traffic = Traffic(load_contract(), other_brake, 5)
    traffic.request_raw = 20_000
    differing = 0
    for episode in (Episode("normal", 400, 1), Episode("request_change", 400, 2)):
        for frames, _reset in traffic.cycles(episode):
            out = py.step(frames)
            assert out == c_same.step(frames)
            differing += out != c_default.step(frames)
    # consistent with its own curve: no failed check, ACTIVE at the end
    assert py.stiffness_errors == c_same.stiffness_errors == 0
    assert py.state == c_same.state == EcuState.ACTIVE
    assert c_same.model_force_raw == py.model_force_raw != 0
    # against the packaged curve the same sensor looks implausible: FAULT
    assert differing > 0 and c_default.stiffness_errors > 0 and c_default.state == EcuState.FAULT
