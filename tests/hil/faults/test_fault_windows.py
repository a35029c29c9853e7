"""Intermittent fault windows (``every=``) and bit fields held by ``stuck`` (shift, width)."""

from __future__ import annotations

import can
import pytest

from firmware_model.com import Com
from firmware_model.com_contract import DriverStatus, load_contract
from firmware_model.e2e import E2EStatus, P02Checker
from firmware_model.com import e2e_config
from firmware_model.errors import InputError
from hil.faults.injector import FaultInjectingBus
from hil.faults.spec import parse_fault_spec

CONTRACT = load_contract()


def test_every_repeats_the_window_of_count_frames():
    fault = parse_fault_spec("drop@ECU_VoltageCmd:start=401,count=3,every=10").faults[0]
    active = [k for k in range(380, 440) if fault.active_at(k)]
    assert active == [401, 402, 403, 411, 412, 413, 421, 422, 423, 431, 432, 433]
    assert parse_fault_spec(fault.describe()).faults[0] == fault


@pytest.mark.parametrize("spec, message", [
    ("drop:every=10", "needs count"),
    ("drop:count=10,every=10", "M < 10"),
    ("drop:count=1,every=1", "every"),
    ("stuck@CORNER_MotorState:byte=1,len=1,value=3", "alive counter"),
    ("stuck@CORNER_MotorState:byte=1,len=1,shift=4,width=4,value=16", "does not fit in 4 bit"),
    ("stuck@CORNER_MotorState:byte=2,len=1,shift=6,width=4", "outside the 1-byte field"),
])
def test_bad_windows_and_fields_are_one_line_errors(spec, message):
    with pytest.raises(InputError, match=message):
        parse_fault_spec(spec)


def test_stuck_holds_only_its_bits_and_keeps_the_frame_valid():
    """The driver status nibble (bits 12..15) held at FAULT in every other MotorState:
    the counter beside it runs on and the CRC is recomputed, so the receiver's E2E
    check accepts every frame."""
    layout = CONTRACT.frame("CORNER_MotorState")
    spec = "stuck@CORNER_MotorState:count=1,every=2,byte=1,len=1,shift=4,width=4,value=4"
    inner = can.Bus(interface="virtual", channel="stuck-bits", receive_own_messages=True)
    bus = FaultInjectingBus(inner, parse_fault_spec(spec))
    sender = Com(CONTRACT, {}, ["CORNER_MotorState"])
    checker = P02Checker(e2e_config(layout))
    reported, statuses = [], []
    try:
        for _ in range(8):
            frame = sender.transmit("CORNER_MotorState", {
                "MotorState_DriverStatus": int(DriverStatus.ACTIVE), "MotorState_SpindlePos": 123})
            bus.send(can.Message(arbitration_id=frame.arbitration_id, data=frame.data, is_extended_id=False))
            msg = inner.recv(1.0)
            assert msg is not None
            statuses.append(checker.check(bytes(msg.data)))
            raw = layout.unpack(bytes(msg.data))
            reported.append(raw["MotorState_DriverStatus"])
            assert raw["MotorState_SpindlePos"] == 123
    finally:
        bus.shutdown()
    assert reported == [int(DriverStatus.FAULT), int(DriverStatus.ACTIVE)] * 4
    assert statuses[0] == E2EStatus.INITIAL and set(statuses[1:]) == {E2EStatus.OK}
