"""The C firmware in the one-process closed loop (`emb-hil sim --controller ecu-c`) sends
the same ECU_VoltageCmd frames as the Python ECU task, cycle by cycle, in every scenario;
so does the full C ECU with each of the other ECU controllers it implements (PI,
fuzzy-rate), against the Python ECU with the same controller."""

from __future__ import annotations

import pytest

from firmware_model.controllers import C_ECU_CONTROLLERS, DEFAULT_CONTROLLER, make_ecu_controller
from firmware_model.ecu_c import c_ecu_unavailable
from firmware_model.ecu_impl import make_ecu_task
from hil.scenarios import SCENARIOS
from hil.sim.closed_loop import make_controller, run_closed_loop
from hil.sim.loop_adapter import FullEcuCycle
from plant.calibration import table_for_params
from plant.corner import BrakeCorner
from plant.physics import load_checked_params

pytestmark = pytest.mark.skipif(c_ecu_unavailable() is not None,
                                reason=str(c_ecu_unavailable()))


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_the_c_ecu_closes_the_loop_with_identical_voltage_frames(name):
    frames, voltages = {}, {}
    for controller in ("ecu", "ecu-c"):
        adapter = make_controller(controller)
        result = run_closed_loop(SCENARIOS[name], adapter, BrakeCorner(load_checked_params(None)))
        frames[controller] = adapter.voltage_frames
        voltages[controller] = [int(v) for v in result.voltage_raw]
    assert len(frames["ecu"]) == round(SCENARIOS[name].duration_s * 1000)
    assert frames["ecu-c"] == frames["ecu"]
    assert voltages["ecu-c"] == voltages["ecu"]
    assert any(voltages["ecu"])  # the loop braked: a closed loop that did nothing proves nothing


def test_ecu_c_in_sim_stays_the_table_controller():
    assert type(make_controller("ecu-c").task.controller) is type(make_ecu_controller(DEFAULT_CONTROLLER))


@pytest.mark.parametrize("controller", sorted(set(C_ECU_CONTROLLERS) - {DEFAULT_CONTROLLER}))
@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_the_c_ecu_with_each_controller_closes_the_loop_with_identical_frames(name, controller):
    frames, voltages = {}, {}
    for impl in ("python", "c"):
        adapter = FullEcuCycle(make_ecu_task(impl, make_ecu_controller(controller),
                                             stiffness=table_for_params(None)))
        result = run_closed_loop(SCENARIOS[name], adapter, BrakeCorner(load_checked_params(None)))
        frames[impl] = adapter.voltage_frames
        voltages[impl] = [int(v) for v in result.voltage_raw]
    assert len(frames["python"]) == round(SCENARIOS[name].duration_s * 1000)
    assert frames["c"] == frames["python"]
    assert voltages["c"] == voltages["python"]
    assert len(set(voltages["python"])) > 10  # the loop braked and regulated
