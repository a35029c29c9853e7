"""The integer controller's per-cycle path: integers only, declared widths."""

from __future__ import annotations

import ast
import inspect
import textwrap

import pytest

from firmware_model.fuzzy_fixed import FixedFuzzyController, quantity_formats

FORBIDDEN_CALLS = {"float", "round", "abs", "divmod", "pow", "complex"}


def _step_source() -> str:
    return textwrap.dedent(inspect.getsource(FixedFuzzyController.step))


def _step_tree(source: str | None = None) -> ast.FunctionDef:
    return ast.parse(_step_source() if source is None else source).body[0]


def float_operations(tree: ast.AST) -> list[str]:
    """The integer-only check of the step path: everything in ``tree`` that is (or may
    be) float arithmetic: float literals, true division, power, any call, and the
    names of float helpers / float libraries."""
    offending = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, float):
            offending.append(f"float literal {node.value}")
        if isinstance(node, (ast.BinOp, ast.AugAssign)) and isinstance(node.op, (ast.Div, ast.Pow)):
            offending.append(f"operator {type(node.op).__name__} at line {node.lineno}")
        if isinstance(node, ast.Call):
            offending.append(f"call at line {node.lineno}")  # no calls at all: pure int ops
        if isinstance(node, ast.Name) and node.id in FORBIDDEN_CALLS | {"math", "np", "numpy"}:
            offending.append(node.id)
    return offending


def test_step_source_has_no_float_literal_true_division_power_or_float_call():
    assert float_operations(_step_tree()) == []


#: one-line float mutations of the real step source: (line as it is, line mutated)
FLOAT_MUTATIONS = {
    "true division": ("index = offset >> shift", "index = offset / (1 << shift)"),
    "augmented true division": ("offset -= self._split", "offset /= 1"),
    "power": ("index = offset >> shift", "index = offset // 2 ** shift"),
    "float literal": ("frac = offset & self._fine_mask", "frac = (offset & self._fine_mask) * 1.0"),
    "float call": ("e = force_error_raw", "e = float(force_error_raw)"),
    "round": ("v = (acc + half) >> out_shift", "v = (acc + half) >> out_shift if acc else round(acc)"),
    "math library": ("values = self._values", "values = self._values if math else None"),
}


@pytest.mark.parametrize("kind", list(FLOAT_MUTATIONS))
def test_the_ast_check_catches_a_float_operation(kind: str):
    """The check above, applied to the real step source: it passes as it is and fails
    for each one-line float mutation of it (so it is not vacuous)."""
    source = _step_source()
    assert float_operations(_step_tree(source)) == []
    line, mutated_line = FLOAT_MUTATIONS[kind]
    assert source.count(line) >= 1, f"the step source no longer has {line!r}: update the mutation"
    mutated = source.replace(line, mutated_line, 1)
    tree = _step_tree(mutated)
    assert isinstance(tree, ast.FunctionDef) and tree.name == "step"
    assert float_operations(tree) != [], kind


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
