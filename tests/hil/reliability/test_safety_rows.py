"""The reliability table's rows for the five holes: the closed-loop reaction through the
real ECU, corner COM and plant on python-can virtual buses (hil.reliability.loop)."""

from __future__ import annotations

import numpy as np
import pytest

from firmware_model.com_contract import EcuState
from hil.reliability.report import EXPERIMENTS, RUN_CYCLES, run_experiment

ROWS = {exp.name: exp for exp in EXPERIMENTS}
#: the ECU's detection of a lost actuator: the watchdog (3 cycles) plus two MotorState
#: reports (10 cycles apart) after the trip
DETECTION_CYCLES = 3 + 10 * 3
#: with a trip in every second report period, the second trip is one period later
DETECTION_CYCLES_ALTERNATE = DETECTION_CYCLES + 10


def _run(name: str):
    reaction, trace, _nominal = run_experiment(ROWS[name].spec, RUN_CYCLES)
    return reaction, trace


@pytest.mark.parametrize("name", ["voltage commands lost from power-on", "voltage commands lost 3 of every 10",
                                  "voltage commands lost 3 of every 20"])
def test_lost_commands_leave_no_drive_unapplied_beyond_the_detection_time(name):
    reaction, trace = _run(name)
    assert reaction.final_state == "FAULT"
    limit = DETECTION_CYCLES_ALTERNATE if name.endswith("every 20") else DETECTION_CYCLES
    assert reaction.lost_drive_cycles <= limit
    assert reaction.unwanted_drive_cycles == 0
    first_fault = int(np.flatnonzero(trace.ecu_state == EcuState.FAULT.value)[0])
    assert (trace.ecu_state[first_fault:] == EcuState.FAULT.value).all()


def test_a_babbler_on_the_command_id_never_drives_while_the_ecu_says_0():
    reaction, trace = _run("babbler on the command ID, ECU in FAULT")
    assert reaction.frames_affected > 0
    assert reaction.unwanted_drive_cycles == 0
    assert (trace.corner_voltage_raw[reaction.inject_cycle:] == 0).all()


def test_one_driver_fault_report_recovers_after_the_full_run():
    reaction, _trace = _run("driver FAULT in one MotorState report")
    assert reaction.reaction_cycles == 0
    assert reaction.recovered_cycles is not None and reaction.recovered_cycles >= 20


@pytest.mark.parametrize("name", ["driver FAULT in every other MotorState report",
                                  "force stuck at 5 kN, one MotorState lost"])
def test_a_fault_that_keeps_coming_back_keeps_the_ecu_in_fault(name):
    reaction, trace = _run(name)
    first_fault = int(np.flatnonzero(trace.ecu_state == EcuState.FAULT.value)[0])
    assert (trace.ecu_state[first_fault:] == EcuState.FAULT.value).all()
    assert (trace.ecu_drive_enable[first_fault:] == 0).all()
    assert reaction.recovered_cycles is None
