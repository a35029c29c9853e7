"""`--controller` for the ECU node: travels to the node processes, builds that law (in
the C ECU too, for the controllers it implements), and is refused with the C ECU for
any other (one line, exit 2)."""

from __future__ import annotations

import argparse

import pytest

from firmware_model.controllers import (C_ECU_CONTROLLERS, DEFAULT_CONTROLLER, ECU_CONTROLLERS,
                                        make_ecu_controller)
from firmware_model.errors import InputError
from firmware_model.fuzzy_fixed import FixedFuzzyController
from firmware_model.pi_control import FixedPiController
from hil.nodes.factory import NodeOptions, add_node_arguments, options_from_args


def _parse(argv):
    parser = argparse.ArgumentParser()
    add_node_arguments(parser)
    return options_from_args(parser.parse_args(argv))


def test_the_default_controller_adds_no_flag_and_a_chosen_one_round_trips():
    assert "--controller" not in NodeOptions().to_argv()
    options = NodeOptions(controller="pi")
    assert _parse(options.to_argv()) == options
    assert _parse([]).controller == DEFAULT_CONTROLLER


def test_the_ecu_node_builds_the_chosen_controller():
    from hil.nodes.ecu import EcuNode

    assert type(EcuNode.create(NodeOptions()).task.controller) is type(make_ecu_controller(DEFAULT_CONTROLLER))
    assert isinstance(EcuNode.create(NodeOptions(controller="fuzzy")).task.controller,
                      FixedFuzzyController)
    assert isinstance(EcuNode.create(NodeOptions(controller="pi")).task.controller,
                      FixedPiController)


#: registered controllers without a C twin (the C ECU refuses them)
NOT_IN_C = sorted(set(ECU_CONTROLLERS) - set(C_ECU_CONTROLLERS))
needs_one_not_in_c = pytest.mark.skipif(not NOT_IN_C, reason="every ECU controller runs in C")


def test_the_c_ecu_node_builds_the_chosen_controller():
    from firmware_model.ecu_c import c_ecu_unavailable
    from hil.nodes.ecu import EcuNode

    if c_ecu_unavailable() is not None:
        pytest.skip(c_ecu_unavailable())
    for name in ("pi", "fuzzy-rate"):
        task = EcuNode.create(NodeOptions(controller=name, ecu_impl="c")).task
        assert type(task).__name__ == "CEcuTask"
        assert type(task.controller) is type(EcuNode.create(NodeOptions(controller=name)).task.controller)
        assert set(task.controller_state) >= {"integ_acc"}  # the C state of that law


@needs_one_not_in_c
def test_a_controller_the_c_ecu_lacks_is_an_input_error():
    for name in NOT_IN_C:
        with pytest.raises(InputError, match="use --ecu python"):
            NodeOptions(controller=name, ecu_impl="c")
    NodeOptions(controller="fuzzy-rate", ecu_impl="c")  # one it implements


@needs_one_not_in_c
def test_emb_hil_run_refuses_it_in_one_line_before_any_work(capsys):
    from hil.cli import main

    name = NOT_IN_C[0]
    assert main(["run", "--ecu", "c", "--controller", name]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"--controller {name}" in err[0]
