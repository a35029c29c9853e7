"""The one-process closed loop: cycle semantics, pluggable controller, fixed vs float."""

from __future__ import annotations

import numpy as np
import pytest

from firmware_model.scaling import CLAMP_FORCE, VOLTAGE
from hil.sim.closed_loop import (DEFAULT_SIM_CONTROLLER, CycleInputs, ForceErrorCycle, cycle_time_s, make_controller,
                             measured_force_raw, run_closed_loop, vcu_every_cycles)
from hil.scenarios import SCENARIOS, get_scenario
from plant.corner import BrakeCorner
from firmware_model.errors import InputError


@pytest.fixture(scope="module")
def corner():
    return BrakeCorner()


@pytest.fixture(scope="module")
def runs(corner):
    out = {}
    for name in SCENARIOS:
        for ctrl in ("fuzzy-fixed", "fuzzy-float"):
            out[name, ctrl] = run_closed_loop(SCENARIOS[name], make_controller(ctrl),
                                              corner, controller_name=ctrl)
    return out


@pytest.mark.parametrize("name", list(SCENARIOS))
def test_fixed_and_float_force_trajectories_agree_within_half_a_percent_of_peak(runs, name):
    fixed, ref = runs[name, "fuzzy-fixed"], runs[name, "fuzzy-float"]
    peak = SCENARIOS[name].peak_n
    deviation = np.max(np.abs(fixed.clamp_force_n - ref.clamp_force_n))
    print(f"\n{name}: max |F_fixed - F_float| = {deviation:.1f} N = {100 * deviation / peak:.3f} % of peak")
    assert deviation <= 0.005 * peak


def test_the_brake_tracks_the_paper_step(runs):
    r = runs["paper-fig7", "fuzzy-fixed"]
    tail = r.t_s >= 0.4
    assert np.max(np.abs(r.command_n[tail] - r.clamp_force_n[tail])) < 0.02 * 10_000
    # dead time of the air gap: no force before the spindle has crossed the gap
    assert np.all(r.clamp_force_n[r.t_s <= 0.15] == 0.0)


class Recorder:
    """A pluggable cycle controller that records what it was given."""

    def __init__(self, voltage_raw: int = 500) -> None:
        self.inputs: list[CycleInputs] = []
        self.voltage_raw = voltage_raw

    def cycle(self, inputs: CycleInputs) -> int:
        self.inputs.append(inputs)
        return self.voltage_raw


def test_cycle_semantics_request_every_10_ms_measured_force_quantised(corner):
    scenario = get_scenario("ramp")
    rec = Recorder(voltage_raw=1500)
    result = run_closed_loop(scenario, rec, corner)
    n = int(round(scenario.duration_s * 1000))
    assert [i.k for i in rec.inputs] == list(range(n)) and len(result.t_s) == n + 1
    for i in rec.inputs:
        sampled_at = i.k - i.k % 10
        assert i.request_updated == (i.k % 10 == 0)
        assert i.request_raw == CLAMP_FORCE.physical_to_raw(scenario.request_n(sampled_at * 1e-3))
        assert i.measured_force_raw == CLAMP_FORCE.physical_to_raw(result.clamp_force_n[i.k])
        assert i.sensors.clamp_force_n == result.clamp_force_n[i.k]
    assert np.all(result.voltage_raw == 1500)


def test_voltage_of_cycle_k_is_held_over_the_cycle(corner):
    """Replaying the recorded voltages on a fresh plant reproduces the run exactly."""
    run = run_closed_loop(get_scenario("paper-fig7"), make_controller("fuzzy-fixed"),
                          corner)
    plant = BrakeCorner()
    forces = [plant.sensors().clamp_force_n]
    for v_raw in run.voltage_raw:
        plant.advance(VOLTAGE.to_physical(int(v_raw)), 1e-3)
        forces.append(plant.sensors().clamp_force_n)
    assert np.array_equal(np.array(forces), run.clamp_force_n)


def test_runs_are_bit_identical(corner):
    a = run_closed_loop(get_scenario("sine"), make_controller("fuzzy-fixed"), corner)
    b = run_closed_loop(get_scenario("sine"), make_controller("fuzzy-fixed"), BrakeCorner())
    assert np.array_equal(a.voltage_raw, b.voltage_raw)
    assert np.array_equal(a.clamp_force_n, b.clamp_force_n)


def test_force_error_adapter_feeds_request_minus_measured():
    seen = []

    class Raw:
        def step(self, e: int) -> int:
            seen.append(e)
            return 7

    inputs = CycleInputs(0, 1200, True, 1500, None)  # type: ignore[arg-type]
    assert ForceErrorCycle(Raw()).cycle(inputs) == 7 and seen == [-300]


def test_controller_returning_a_float_is_rejected(corner):
    with pytest.raises(TypeError, match="not an int16 voltage raw"):
        run_closed_loop(get_scenario("step"), Recorder(voltage_raw=1.5), corner)  # type: ignore[arg-type]


def test_rate_must_give_whole_vcu_periods():
    assert vcu_every_cycles(1000) == 10 and vcu_every_cycles(2000) == 20
    with pytest.raises(InputError, match="multiple of 100 Hz"):
        vcu_every_cycles(1050)
    assert cycle_time_s(300) == 0.3 and cycle_time_s(13) == 13 * 1e-3
    assert measured_force_raw(49_999.6) == 50_000 and measured_force_raw(61_000.0) == 50_000
    assert measured_force_raw(12.5) == 13 and measured_force_raw(0.4) == 0


def test_other_rate_runs_with_the_vcu_still_every_10_ms(corner):
    rec = Recorder()
    run_closed_loop(get_scenario("step"), rec, corner, rate_hz=2000)
    assert [i.k for i in rec.inputs if i.request_updated][:3] == [0, 20, 40]


def test_full_ecu_task_plugged_into_the_loop_reproduces_the_controller_voltages(corner):
    """The ECU task (COM, E2E, state machine) adds no change to the voltage sequence."""
    scenario = get_scenario("release")
    bare = run_closed_loop(scenario, make_controller(DEFAULT_SIM_CONTROLLER), corner)
    full = run_closed_loop(scenario, make_controller("ecu"), corner)
    assert np.array_equal(bare.voltage_raw, full.voltage_raw)
    assert np.count_nonzero(full.voltage_raw) > 100


def test_the_full_ecu_is_calibrated_to_the_brake_of_the_run(tmp_path):
    """Another brake (pad gap 0.30 mm instead of 0.37 mm, inside the file's realistic
    range): the ECU's stiffness check must use that brake's curve, or a healthy sensor
    looks implausible and the ECU latches FAULT (measured before the fix: 7.5 kN short)."""
    from plant.params import DEFAULT_PARAMS_PATH, load_params

    text = DEFAULT_PARAMS_PATH.read_text()
    assert "pad_gap_m = 0.37e-3" in text
    other = tmp_path / "gap030.toml"
    other.write_text(text.replace("pad_gap_m = 0.37e-3", "pad_gap_m = 0.30e-3"))
    scenario = get_scenario("step")
    bare = run_closed_loop(scenario, make_controller(DEFAULT_SIM_CONTROLLER), BrakeCorner(load_params(other)))
    full = run_closed_loop(scenario, make_controller("ecu", str(other)), BrakeCorner(load_params(other)))
    assert np.array_equal(bare.voltage_raw, full.voltage_raw)  # never FAULT, same commands
