"""Plant variants: the named tolerances, sensor noise, supply, the hot-pad drift."""

from __future__ import annotations

import numpy as np
import pytest

from firmware_model.errors import InputError
from hil.cli import main
from hil.scenarios import StepScenario
from hil.sim.closed_loop import make_controller
from hil.sim.plants import PLANT_VARIANTS, PadDrift, PlantVariant, get_variant, run_on_plant
from plant.params import load_params

BASE = load_params()
HOLD = StepScenario("short-hold", "6 kN from 0.01 s", 0.2, 0.01, 0.01, level_n=6_000.0)

EXPECTED = {
    "stiffness-30": {"pad_n_per_m": 0.7, "caliper_n_per_m": 0.7},
    "stiffness+30": {"pad_n_per_m": 1.3, "caliper_n_per_m": 1.3},
    "friction-x0.5": {k: 0.5 for k in ("sun_static_nm", "sun_load_coefficient", "planet_static_nm",
                                       "planet_load_coefficient", "nut_static_nm", "nut_load_m",
                                       "caliper_pin_n")},
    "friction-x2": {k: 2.0 for k in ("sun_static_nm", "sun_load_coefficient", "planet_static_nm",
                                     "planet_load_coefficient", "nut_static_nm", "nut_load_m",
                                     "caliper_pin_n")},
    "gap-50": {"pad_gap_m": 0.5},
    "gap+50": {"pad_gap_m": 1.5},
}


@pytest.mark.parametrize("name", list(PLANT_VARIANTS))
def test_every_variant_passes_the_physics_check_and_changes_only_its_keys(name):
    variant = get_variant(name)
    variant.check(BASE)
    params = variant.params(BASE)
    factors = EXPECTED.get(name, {})
    for key in type(BASE).__dataclass_fields__:
        want = getattr(BASE, key) * factors.get(key, 1.0)
        assert getattr(params, key) == pytest.approx(want, rel=1e-12), key
    corner = variant.corner(BASE)
    assert corner.supply_v == (12.0 if name == "supply-12v" else None)


def test_unknown_variant_is_one_line_listing_the_known_ones():
    with pytest.raises(InputError) as err:
        get_variant("stiff")
    assert "stiffness-30" in str(err.value) and "hot-pad" in str(err.value)
    assert "\n" not in str(err.value)


def test_the_supply_variant_limits_the_bound_voltage():
    assert get_variant("supply-12v").voltage_limit_v(20.0) == 12.0
    assert get_variant("nominal").voltage_limit_v(20.0) == 20.0


def test_gap_variant_delays_the_contact():
    def contact_s(plant):
        r = run_on_plant(HOLD, make_controller("fuzzy-fixed"), get_variant(plant), BASE, rate_hz=1000)
        return r.t_s[np.argmax(r.clamp_force_n > 0)]
    assert contact_s("gap-50") < contact_s("nominal") < contact_s("gap+50")


def test_noise_reaches_the_controller_not_the_metrics_and_is_reproducible():
    noisy = get_variant("noise-50n")
    runs = [run_on_plant(HOLD, make_controller("fuzzy-fixed"), noisy, BASE, rate_hz=1000)
            for _ in range(2)]
    np.testing.assert_array_equal(runs[0].measured_force_raw, runs[1].measured_force_raw)
    r = runs[0]
    held = r.t_s > 0.15
    residual = r.measured_force_raw[held] - r.clamp_force_n[held]
    assert np.std(residual) == pytest.approx(50.0, rel=0.25)     # the sensor's 50 N rms
    # the recorded force is the model's: smooth, no 50 N sample-to-sample jumps
    assert np.max(np.abs(np.diff(r.clamp_force_n[held]))) < 50.0
    ideal = run_on_plant(HOLD, make_controller("fuzzy-fixed"), get_variant("nominal"), BASE,
                         rate_hz=1000)
    assert np.max(np.abs(ideal.measured_force_raw - ideal.clamp_force_n)) <= 0.5


def test_pad_drift_schedule_and_its_effect_during_a_hold():
    drift = PadDrift(start_s=0.1, duration_s=0.05, end_factor=0.8)
    assert drift.factor(0.0999) == 1.0
    assert drift.factor(0.1) == pytest.approx(1.0 - 0.2 / 5)
    assert drift.factor(0.149) == pytest.approx(0.8) and drift.factor(5.0) == pytest.approx(0.8)
    steps = [drift.factor(0.1 + 0.001 * k) for k in range(60)]
    assert all(a >= b for a, b in zip(steps, steps[1:]))
    hot = PlantVariant("hot-test", "fast drift", drift=drift)
    r_hot = run_on_plant(HOLD, make_controller("fuzzy-fixed"), hot, BASE, rate_hz=1000)
    r_cold = run_on_plant(HOLD, make_controller("fuzzy-fixed"), get_variant("nominal"), BASE,
                          rate_hz=1000)
    before = r_hot.t_s <= 0.1
    np.testing.assert_array_equal(r_hot.clamp_force_n[before], r_cold.clamp_force_n[before])
    after = r_hot.t_s > 0.1
    assert np.max(np.abs(r_hot.clamp_force_n[after] - r_cold.clamp_force_n[after])) > 20.0
    corner = hot.corner(BASE)
    for _ in range(160):
        corner.advance(0.0, 1e-3)
    assert corner.params.pad_n_per_m == pytest.approx(0.8 * BASE.pad_n_per_m)
    corner.reset()
    assert corner.params.pad_n_per_m == BASE.pad_n_per_m


def test_sim_takes_a_plant_variant(capsys):
    assert main(["sim", "--scenario", "paper-fig7", "--plant", "gap+50"]) == 0
    out = capsys.readouterr().out.strip().splitlines()[-1]
    assert '"plant": "gap+50"' in out


def test_sim_unknown_plant_is_one_line_exit_2(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["sim", "--plant", "nope"])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "nope" in err[0] and "hot-pad" in err[0]
