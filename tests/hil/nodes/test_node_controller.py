"""`--controller` for the ECU node: travels to the node processes, builds that law,
and is refused with the C ECU for any but the table controller (one line, exit 2)."""

from __future__ import annotations

import argparse

import pytest

from firmware_model.controllers import DEFAULT_CONTROLLER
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

    assert isinstance(EcuNode.create(NodeOptions()).task.controller, FixedFuzzyController)
    assert isinstance(EcuNode.create(NodeOptions(controller="pi")).task.controller,
                      FixedPiController)


def test_a_non_table_controller_with_the_c_ecu_is_an_input_error():
    with pytest.raises(InputError, match="C ECU runs the table controller only"):
        NodeOptions(controller="fuzzy-rate", ecu_impl="c")


def test_emb_hil_run_refuses_it_in_one_line_before_any_work(capsys):
    from hil.cli import main

    assert main(["run", "--ecu", "c", "--controller", "pi"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--controller pi" in err[0]
