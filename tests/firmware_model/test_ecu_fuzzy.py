"""The ECU task with the real integer fuzzy controller (firmware_model.fuzzy_fixed)."""

from __future__ import annotations

import cantools

from firmware_model.com import Com
from firmware_model.com_contract import DEFAULT_DBC_PATH, EcuState, load_contract
from firmware_model.ecu import EcuTask
from firmware_model.ecu_config import EcuConfig
from firmware_model.fuzzy_fixed import FixedFuzzyController

DB = cantools.database.load_file(DEFAULT_DBC_PATH, strict=True)
CONTRACT = load_contract()


def test_fuzzy_ecu_commands_the_controller_output_from_cycle_0() -> None:
    ctrl = FixedFuzzyController.load()
    reference = FixedFuzzyController.load()
    # forces jump across the whole range from cycle to cycle here (controller coverage,
    # not physics): the gradient check is opened to the full span for this test
    ecu = EcuTask(ctrl, EcuConfig(force_gradient_max_n_per_cycle=50_000))
    senders = Com(CONTRACT, {}, ["CORNER_ClampForce", "CORNER_MotorState", "VCU_BrakeRequest"])
    forces = [0, 0, 150, 900, 4000, 9000, 12_000, 20_000, 39_000, 50_000]
    requests = [0, 10_000, 10_000, 40_000, 0, 5_000, 12_000, 20_000, 0, 50_000]
    for k in range(100):
        force, request = forces[k % 10], requests[k // 10]
        rx = [senders.transmit("CORNER_ClampForce", {"ClampForce_Measured": force})]
        if k % 10 == 0:
            rx.append(senders.transmit("CORNER_MotorState", {"MotorState_DriverStatus": 1}))
            rx.append(senders.transmit("VCU_BrakeRequest", {"BrakeRequest_ClampForce": request}))
        out = ecu.step(rx)
        volts = DB.decode_message(0xA0, out[0].data, scaling=False)["VoltageCmd_MotorVoltage"]
        assert ecu.state == EcuState.ACTIVE
        assert volts == reference.step(request - force)
        assert -2400 <= volts <= 2400
        if k == 0:
            assert volts == 0  # zero request, zero force, cycle 0
