"""Fuzzing frame decoding and E2E checks: random frames into the ECU's and corner's COM.

Whatever arrives (any identifier, DLC 0..8, any bytes, mutated valid frames, many per
cycle), ``Com.receive`` returns one RxResult per frame type, never raises, reports a
status of the standard's set, and only in-range values are ever passed on.
"""

from __future__ import annotations

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from firmware_model.com import Com
from firmware_model.com_contract import (
    CORNER_CLAMP_FORCE,
    CORNER_MOTOR_STATE,
    ECU_VOLTAGE_CMD,
    VCU_BRAKE_REQUEST,
    load_contract,
)
from firmware_model.e2e import E2EStatus
from firmware_model.frames import CanFrame
from hil.reliability.e2e_coverage import realistic_frames

FUZZ = settings(max_examples=1000, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.too_slow])

CONTRACT = load_contract()
IDS = [layout.frame_id for layout in CONTRACT.frames]
VALID = {CONTRACT.frame(n).frame_id: realistic_frames(CONTRACT, n) for n in
         (CORNER_CLAMP_FORCE, CORNER_MOTOR_STATE, VCU_BRAKE_REQUEST, ECU_VOLTAGE_CMD)}


@st.composite
def frame(draw: st.DrawFn) -> CanFrame:
    kind = draw(st.sampled_from(["random", "valid", "mutated"]))
    ident = draw(st.one_of(st.sampled_from(IDS), st.integers(0, 0x7FF)))
    if kind == "random" or ident not in VALID:
        return CanFrame(ident, draw(st.binary(max_size=8)))
    data = bytearray(draw(st.sampled_from(VALID[ident])))
    if kind == "mutated":
        pos = draw(st.integers(0, len(data) - 1))
        data[pos] = draw(st.integers(0, 255))
        if draw(st.booleans()):
            data = data[: draw(st.integers(0, len(data)))]
    return CanFrame(ident, bytes(data))


cycles = st.lists(st.lists(frame(), max_size=4), min_size=1, max_size=8)


def _check(com: Com, rx_cycles: list[list[CanFrame]]) -> None:
    for frames in rx_cycles:
        results = com.receive(frames)
        assert set(results) == set(com.rx)
        for name, r in results.items():
            assert isinstance(r.status, E2EStatus)
            layout = CONTRACT.frame(name)
            if r.values is not None:
                assert not layout.out_of_range(r.values)  # only in-range data is passed on
            assert r.timed_out == (r.cycles_since_valid >= com.rx[name].timeout_cycles)
            n = sum(1 for f in frames if f.arbitration_id == layout.frame_id)
            assert r.frames == n
            assert r.length_errors == sum(
                1 for f in frames if f.arbitration_id == layout.frame_id and len(f.data) != layout.dlc)


@FUZZ
@given(rx_cycles=cycles)
def test_ecu_com_survives_any_frames(rx_cycles: list[list[CanFrame]]) -> None:
    com = Com(CONTRACT, {CORNER_CLAMP_FORCE: 3, CORNER_MOTOR_STATE: 30, VCU_BRAKE_REQUEST: 30}, ())
    _check(com, rx_cycles)


@settings(FUZZ, max_examples=500)
@given(rx_cycles=cycles)
def test_corner_com_survives_any_frames(rx_cycles: list[list[CanFrame]]) -> None:
    com = Com(CONTRACT, {ECU_VOLTAGE_CMD: 3}, ())
    _check(com, rx_cycles)


@settings(FUZZ, max_examples=1000)
@given(data=st.binary(min_size=0, max_size=8), ident=st.sampled_from(IDS))
def test_unpack_of_any_payload_of_the_right_length_gives_field_values(data: bytes, ident: int) -> None:
    layout = CONTRACT.by_id()[ident]
    payload = (data + bytes(8))[: layout.dlc]
    raw = layout.unpack(payload)
    for sig in layout.signals:
        assert sig.raw_min <= raw[sig.name] <= sig.raw_max
    assert bytes(layout.pack(raw)) == payload or layout.dlc * 8 > sum(s.length for s in layout.signals)
