"""The raw controller protocol's request extension: EcuTask passes the request to a
controller with ``takes_request``, calls ``reset`` on READY -> ACTIVE, and keeps the
single-argument call for every other controller."""

from __future__ import annotations

import pytest

from firmware_model.controllers import C_ECU_CONTROLLERS, ECU_CONTROLLERS, check_controller, make_ecu_controller
from firmware_model.ecu import EcuTask, controller_step
from firmware_model.errors import InputError


class OneArg:
    def __init__(self):
        self.calls = []

    def step(self, force_error_raw):
        self.calls.append(force_error_raw)
        return 7


class TwoArg:
    takes_request = True

    def __init__(self):
        self.calls, self.resets = [], 0

    def step(self, force_error_raw, request_raw):
        self.calls.append((force_error_raw, request_raw))
        return -7

    def reset(self):
        self.resets += 1


def test_controller_step_dispatches_on_takes_request():
    one, two = OneArg(), TwoArg()
    assert controller_step(one, -300, 1000) == 7 and one.calls == [-300]
    assert controller_step(two, -300, 1000) == -7 and two.calls == [(-300, 1000)]


def _active_task(controller):
    from hil.sim.closed_loop import CycleInputs
    from hil.sim.loop_adapter import FullEcuCycle
    from plant.corner import BrakeCorner

    corner = BrakeCorner()
    adapter = FullEcuCycle(EcuTask(controller))
    for k in range(3):
        adapter.cycle(CycleInputs(k, 5000, k % 10 == 0, 0, corner.sensors()))  # open: 0 N
    return adapter


def test_ecu_task_gives_a_request_taking_controller_error_and_request_and_resets_it():
    two = TwoArg()
    _active_task(two)
    assert two.resets == 1
    assert two.calls == [(5000, 5000)] * 3


def test_ecu_task_calls_a_one_argument_controller_as_before():
    one = OneArg()
    _active_task(one)
    assert one.calls == [5000] * 3


def test_registry_builds_every_controller_and_refuses_unknown_and_c_only_mismatch():
    for name in ECU_CONTROLLERS:
        assert callable(make_ecu_controller(name).step)
    with pytest.raises(InputError, match="unknown ECU controller"):
        check_controller("bang-bang")
    for name in ECU_CONTROLLERS:  # the C ECU runs those C_ECU_CONTROLLERS names, refuses the others
        if name in C_ECU_CONTROLLERS:
            check_controller(name, "c")
        else:
            with pytest.raises(InputError, match="use --ecu python"):
                check_controller(name, "c")
    assert {"fuzzy", "pi", "fuzzy-rate"} <= set(C_ECU_CONTROLLERS)
