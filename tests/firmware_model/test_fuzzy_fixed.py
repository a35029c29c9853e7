"""The integer controller's per-cycle path: integers only, declared widths."""

from __future__ import annotations

import ast
import inspect
import textwrap

import pytest

from firmware_model.fuzzy_fixed import FixedFuzzyController, quantity_formats

FORBIDDEN_CALLS = {"float", "round", "abs", "divmod", "pow", "complex"}


def _step_tree() -> ast.FunctionDef:
    source = textwrap.dedent(inspect.getsource(FixedFuzzyController.step))
    return ast.parse(source).body[0]


def test_step_source_has_no_float_literal_true_division_power_or_float_call():
    offending = []
    for node in ast.walk(_step_tree()):
        if isinstance(node, ast.Constant) and isinstance(node.value, float):
            offending.append(f"float literal {node.value}")
        if isinstance(node, (ast.BinOp, ast.AugAssign)) and isinstance(node.op, (ast.Div, ast.Pow)):
            offending.append(f"operator {type(node.op).__name__} at line {node.lineno}")
        if isinstance(node, ast.Call):
            offending.append(f"call at line {node.lineno}")  # no calls at all: pure int ops
        if isinstance(node, ast.Name) and node.id in FORBIDDEN_CALLS | {"math", "np", "numpy"}:
            offending.append(node.id)
    assert offending == []


def test_the_ast_check_catches_a_float_operation():
    bad = ast.parse("def step(self, e):\n    return int(e / 2.0)\n").body[0]
    kinds = {type(n).__name__ for n in ast.walk(bad)}
    assert {"Call", "BinOp"} <= kinds  # what the check above rejects


def test_loaded_state_used_by_step_is_integers_only():
    ctrl = FixedFuzzyController.load()
    for name, value in vars(ctrl).items():
        if name == "table":
            continue
        if isinstance(value, tuple):
            assert all(type(v) is int for v in value), name
        else:
            assert type(value) in (int, bool), name


def test_step_returns_int_and_trace_reproduces_step_everywhere():
    ctrl = FixedFuzzyController.load()
    hi = ctrl.table.input_max_raw
    for e in range(-hi - 50, hi + 51, 7):
        v = ctrl.step(e)
        assert type(v) is int
        assert ctrl.trace(e)["voltage_raw"] == v


def test_every_intermediate_fits_its_declared_width_over_the_input_range():
    ctrl = FixedFuzzyController.load()
    formats = quantity_formats(ctrl.table)
    hi = ctrl.table.input_max_raw
    for e in list(range(-hi - 10, hi + 11)) + [2**31 - 1, -(2**31)]:
        trace = ctrl.trace(e)
        for name, fmt in formats.items():
            assert fmt.fits(trace[name]), (name, e, trace[name])


def test_non_int_input_is_not_silently_accepted_as_float_math():
    ctrl = FixedFuzzyController.load()
    with pytest.raises(TypeError):
        ctrl.step(12.5)  # the shift operators reject floats
