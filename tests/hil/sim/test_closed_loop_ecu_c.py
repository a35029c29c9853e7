"""The C firmware in the one-process closed loop (`emb-hil sim --controller ecu-c`) sends
the same ECU_VoltageCmd frames as the Python ECU task, cycle by cycle, in every scenario."""

from __future__ import annotations

import pytest

from firmware_model.ecu_c import c_ecu_unavailable
from hil.scenarios import SCENARIOS
from hil.sim.closed_loop import make_controller, run_closed_loop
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
