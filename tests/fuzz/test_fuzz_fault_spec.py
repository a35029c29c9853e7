"""Fuzzing the --fault SPEC grammar: any text -> a plan or a one-line InputError."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_model.errors import InputError
from firmware_model.com_contract import frame_ids
from hil.faults.spec import KIND_KEYS, FaultPlan, parse_fault_spec

FRAME_IDS = frame_ids()

FUZZ = settings(max_examples=1000, deadline=None, derandomize=True)

ALPHABET = st.sampled_from(list("@:;,=+.x0123456789abcdefABCDEF -_\n\t") + list(KIND_KEYS) + list(FRAME_IDS)
                           + ["p", "ms", "bits", "pos", "mode", "start", "count", "dir", "seed", "freeze", "rx"])


@FUZZ
@given(text=st.one_of(st.text(max_size=60), st.lists(ALPHABET, max_size=25).map("".join)))
def test_any_text_parses_or_is_rejected_in_one_line(text: str) -> None:
    try:
        plan = parse_fault_spec(text)
    except InputError as err:
        message = str(err)
        assert message.startswith("--fault ") and "\n" not in message, message
        return
    assert isinstance(plan, FaultPlan) and plan.faults
    assert parse_fault_spec(plan.describe()) == plan


@st.composite
def valid_item(draw: st.DrawFn) -> str:
    kind = draw(st.sampled_from(sorted(KIND_KEYS)))
    text = kind
    if draw(st.booleans()):
        names = draw(st.lists(st.sampled_from(sorted(FRAME_IDS) + ["0x0B0", "160", "0x7ff"]), min_size=1, max_size=3))
        text += "@" + "+".join(names)
    params = []
    if draw(st.booleans()):
        params.append(f"start={draw(st.integers(0, 10**6))}")
    if draw(st.booleans()):
        params.append(f"count={draw(st.integers(1, 10**6))}")
    if kind in ("drop", "flip") and draw(st.booleans()):
        params.append(f"p={draw(st.floats(0, 1)):.6f}")
    if kind == "delay":
        params.append(f"ms={draw(st.floats(0, 100)):.3f}")
    if kind == "counter":
        params.append("mode=" + draw(st.sampled_from(["freeze", "repeat", "skip"])))
    return text + (":" + ",".join(params) if params else "")


@settings(FUZZ, max_examples=300)
@given(items=st.lists(valid_item(), min_size=1, max_size=4), seed=st.integers(0, 2**63 - 1))
def test_valid_specs_parse_and_describe_round_trips(items: list[str], seed: int) -> None:
    plan = parse_fault_spec([f"seed={seed}"] + items)
    assert plan.seed == seed and len(plan.faults) == len(items)
    assert parse_fault_spec(plan.describe()) == plan
