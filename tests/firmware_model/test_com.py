"""The COM layer: per-frame E2E, range checks, timeouts in task cycles, receive status."""

from __future__ import annotations

import ast
import inspect

import pytest

import firmware_model.com as com_module
import firmware_model.e2e as e2e_module
import firmware_model.frames as frames_module
from firmware_model.com import Com, RxChannel, RxResult, TxChannel
from firmware_model.com_contract import load_contract
from firmware_model.e2e import E2EStatus as S
from firmware_model.frames import CanFrame

CONTRACT = load_contract()


def force_tx() -> TxChannel:
    return TxChannel(CONTRACT.frame("CORNER_ClampForce"))


def test_starts_timed_out_then_valid_then_counts_cycles() -> None:
    rx, tx = RxChannel(CONTRACT.frame("CORNER_ClampForce"), timeout_cycles=3), force_tx()
    assert rx.cycle([]).timed_out
    r = rx.cycle([tx.frame({"ClampForce_Measured": 1234}).data])
    assert (r.status, r.valid, r.values["ClampForce_Measured"], r.cycles_since_valid, r.timed_out) == (
        S.INITIAL, True, 1234, 0, False)
    ages = [(rx.cycle([]).cycles_since_valid, rx.cycles_since_valid >= 3) for _ in range(3)]
    assert ages == [(1, False), (2, False), (3, True)]


def test_one_ms_frame_missing_is_no_new_data_every_cycle() -> None:
    rx, tx = RxChannel(CONTRACT.frame("CORNER_ClampForce"), 3), force_tx()
    rx.cycle([tx.frame({}).data])
    assert [rx.cycle([]).status for _ in range(2)] == [S.NONEWDATA] * 2
    tx.frame({})  # lost on the bus
    r = rx.cycle([tx.frame({}).data])
    assert r.status == S.OKSOMELOST and r.valid


def request_channel() -> tuple[RxChannel, TxChannel]:
    layout = CONTRACT.frame("VCU_BrakeRequest")  # 10 ms frame
    assert layout.cycle_time_ms == 10
    return RxChannel(layout, 30), TxChannel(layout)


def test_ten_ms_frame_checks_no_new_data_once_per_missed_slot() -> None:
    """Gaps of 1, 2 and 3 missed 10 ms slots, each after frames on time: every missed
    slot (not every empty cycle) is one NONEWDATA check, so MaxDeltaCounter grows by one
    per missed slot and the no-new-data count is the number of slots missed; frames on
    time in between reset both."""
    rx, tx = request_channel()

    def on_time(n: int) -> None:
        """n frames on their period; each is OK (counter delta 1, nothing missed)."""
        for _ in range(n):
            r = rx.cycle([tx.frame({}).data])
            assert r.status in (S.OK, S.INITIAL) and r.valid
            for _ in range(9):
                assert rx.cycle([]).status == S.NONEWDATA
                assert rx.checker.no_new_or_repeated_data_counter == 0  # no slot missed yet
            assert rx.checker.max_delta_counter == 1

    def gap(slots: int, lost_frames: int) -> RxResult:
        """``slots`` whole periods without a frame (after the 9 empty cycles of the last
        on-time period), ``lost_frames`` counters skipped, then the next frame."""
        for i in range(1, slots + 1):
            for _ in range(10):
                rx.cycle([])
            assert rx.checker.no_new_or_repeated_data_counter == i, (slots, i)
            assert rx.checker.max_delta_counter == 1 + i, (slots, i)
        for _ in range(lost_frames):
            tx.frame({})
        return rx.cycle([tx.frame({}).data])

    on_time(3)
    r = gap(1, lost_frames=1)  # delta 2 <= 1 + 1 missed slot + 1
    assert (r.status, rx.checker.lost_data, r.valid) == (S.OKSOMELOST, 1, True)
    on_time(2)
    r = gap(2, lost_frames=2)
    assert (r.status, rx.checker.lost_data, r.valid) == (S.OKSOMELOST, 2, True)
    on_time(2)
    r = gap(1, lost_frames=2)  # delta 3: still inside the window widened by 1 slot
    assert (r.status, rx.checker.lost_data, r.valid) == (S.OKSOMELOST, 2, True)
    on_time(1)
    r = gap(1, lost_frames=3)  # delta 4 > 1 + 1 + 1: one more lost than the slots allow
    assert (r.status, r.valid, r.e2e_error) == (S.WRONGSEQUENCE, False, True)
    assert rx.cycle([]).status == S.NONEWDATA
    for _ in range(8):
        rx.cycle([])
    assert rx.cycle([tx.frame({}).data]).status == S.SYNC  # resynchronised, one SYNC
    for _ in range(9):
        rx.cycle([])
    on_time(2)
    r = gap(3, lost_frames=3)  # 3 slots > MaxNoNewOrRepeatedData: SYNC, SYNC, then OK
    assert (r.status, r.valid) == (S.SYNC, False)
    for expected in (S.SYNC, S.OK):
        for _ in range(9):
            rx.cycle([])
        assert rx.cycle([tx.frame({}).data]).status == expected


def test_missed_slot_count_restarts_at_every_frame_on_time() -> None:
    """Frames at cycles 0 and 10 on time; the frame at cycle 20 skips 2 counters
    (delta 3). No slot was missed since the frame at 10, so the window is delta 1..2:
    WRONGSEQUENCE. (Counting the empty cycles since cycle 0 instead would see a missed
    slot at cycle 11..20 and accept delta 3 as OKSOMELOST.)"""
    rx, tx = request_channel()
    statuses = []
    for k in range(21):
        if k in (0, 10):
            frames = [tx.frame({}).data]
        elif k == 20:
            tx.frame({})
            tx.frame({})  # two frames skipped by the sender: counter jump of 3
            frames = [tx.frame({}).data]
        else:
            frames = []
        statuses.append(rx.cycle(frames).status)
    assert statuses[0] == S.INITIAL and statuses[10] == S.OK
    assert statuses[20] == S.WRONGSEQUENCE and rx.checker.no_new_or_repeated_data_counter == 0


def test_two_frames_in_one_cycle_newest_wins() -> None:
    rx, tx = RxChannel(CONTRACT.frame("CORNER_ClampForce"), 3), force_tx()
    r = rx.cycle([tx.frame({"ClampForce_Measured": 1}).data, tx.frame({"ClampForce_Measured": 2}).data])
    assert r.frames == 2 and r.status == S.OK and r.values["ClampForce_Measured"] == 2


def test_rate_check_drops_every_frame_of_a_cycle_beyond_the_burst_unchecked() -> None:
    rx, tx = RxChannel(CONTRACT.frame("CORNER_ClampForce"), 3, burst_frames=1), force_tx()
    assert rx.cycle([tx.frame({"ClampForce_Measured": 5}).data]).valid
    r = rx.cycle([tx.frame({"ClampForce_Measured": 1}).data, tx.frame({"ClampForce_Measured": 2}).data])
    assert (r.frames, r.rate_error, r.valid, r.invalid_frame, r.e2e_error) == (2, True, False, True, False)
    assert r.status == S.NONEWDATA and r.cycles_since_valid == 1  # a missed slot, no E2E check
    assert rx.total_rate_errors == 1 and rx.last_values["ClampForce_Measured"] == 5
    # the two unchecked frames count as lost: the next one is accepted (delta 3)
    r = rx.cycle([tx.frame({"ClampForce_Measured": 3}).data])
    assert r.status == S.OKSOMELOST and r.values["ClampForce_Measured"] == 3 and not r.rate_error


def test_rate_check_allows_a_catch_up_burst_on_the_nominal_rate() -> None:
    """B = 3: after a 2-cycle stall the 3 delayed frames arrive together: all checked,
    the newest used; a sender faster than its period is cut off after B extra frames."""
    rx, tx = RxChannel(CONTRACT.frame("CORNER_ClampForce"), 3, burst_frames=3), force_tx()
    for _ in range(5):
        assert rx.cycle([tx.frame({}).data]).valid
    assert not rx.cycle([]).valid and not rx.cycle([]).valid
    r = rx.cycle([tx.frame({"ClampForce_Measured": v}).data for v in (1, 2, 3)])
    assert r.valid and not r.rate_error and r.values["ClampForce_Measured"] == 3 and r.status == S.OK
    # the burst used the slack: a frame ahead of the period now is cut off at once
    assert rx.cycle([tx.frame({}).data, tx.frame({}).data]).rate_error
    # a babbler adding one frame per cycle to a channel on its nominal rate
    rx = RxChannel(CONTRACT.frame("CORNER_ClampForce"), 3, burst_frames=3)
    for _ in range(5):
        assert rx.cycle([tx.frame({}).data]).valid
    results = [rx.cycle([tx.frame({}).data, tx.frame({}).data]) for _ in range(6)]
    assert [x.rate_error for x in results] == [False, False, True, True, True, True]
    # 4 frames in one cycle exceed B = 3 at once
    rx2 = RxChannel(CONTRACT.frame("CORNER_ClampForce"), 3, burst_frames=3)
    assert rx2.cycle([tx.frame({}).data] * 4).rate_error
    # wrong-length frames count too (a flood is a flood)
    rx3 = RxChannel(CONTRACT.frame("CORNER_ClampForce"), 3, burst_frames=1)
    r = rx3.cycle([tx.frame({}).data, b"\x00"])
    assert r.rate_error and r.length_errors == 0 and not r.valid
    with pytest.raises(ValueError, match="burst_frames"):
        RxChannel(CONTRACT.frame("CORNER_ClampForce"), 3, burst_frames=0)


def test_rate_check_of_a_10_ms_frame_counts_in_its_period() -> None:
    rx = RxChannel(CONTRACT.frame("VCU_BrakeRequest"), 30, burst_frames=1)
    tx = TxChannel(CONTRACT.frame("VCU_BrakeRequest"))
    assert rx.cycle([tx.frame({}).data]).valid
    for _ in range(8):
        rx.cycle([])
    assert rx.cycle([tx.frame({}).data]).rate_error  # 9 cycles after the last: too early
    for _ in range(9):
        rx.cycle([])
    assert not rx.cycle([tx.frame({}).data]).rate_error  # on its 10 ms period again


def test_com_rate_checks_only_the_named_channels() -> None:
    com = Com(CONTRACT, {"CORNER_ClampForce": 3, "VCU_BrakeRequest": 30}, [],
              rx_burst_frames={"CORNER_ClampForce": 1})
    assert com.rx["VCU_BrakeRequest"].burst_frames is None
    f = force_tx()
    out = com.receive([f.frame({}), f.frame({})])
    assert out["CORNER_ClampForce"].rate_error
    with pytest.raises(ValueError, match="ECU_VoltageCmd"):
        Com(CONTRACT, {"CORNER_ClampForce": 3}, [], rx_burst_frames={"ECU_VoltageCmd": 1})


def test_range_error_makes_the_frame_invalid() -> None:
    rx, tx = RxChannel(CONTRACT.frame("CORNER_ClampForce"), 3), force_tx()
    r = rx.cycle([tx.frame({"ClampForce_Measured": 50_001}).data])
    assert r.status == S.INITIAL and r.range_error and not r.valid and r.invalid_frame


def test_wrong_dlc_dropped_before_e2e() -> None:
    rx, tx = RxChannel(CONTRACT.frame("CORNER_ClampForce"), 3), force_tx()
    r = rx.cycle([tx.frame({}).data + b"\x00"])
    assert r.length_errors == 1 and r.status == S.NONEWDATA and not r.valid
    assert rx.total_length_errors == 1


def test_com_dispatches_by_id_and_ignores_others() -> None:
    com = Com(CONTRACT, {"CORNER_ClampForce": 3, "VCU_BrakeRequest": 30}, ["ECU_VoltageCmd"])
    f = force_tx().frame({"ClampForce_Measured": 77})
    out = com.receive([f, CanFrame(0x123, b"\x01")])
    assert out["CORNER_ClampForce"].values["ClampForce_Measured"] == 77
    assert out["VCU_BrakeRequest"].status == S.NONEWDATA
    assert com.ignored_frames == 1
    v = com.transmit("ECU_VoltageCmd", {"VoltageCmd_MotorVoltage": -2400})
    assert v.arbitration_id == 0xA0 and v.data[1] & 0x0F == 1


def test_can_frame_validation() -> None:
    with pytest.raises(ValueError):
        CanFrame(0x800, b"")
    with pytest.raises(ValueError):
        CanFrame(0x100, bytes(9))
    assert CanFrame(0x100, bytearray(b"\x01")).data == b"\x01"


@pytest.mark.parametrize("module", [com_module, e2e_module, frames_module])
def test_per_cycle_path_has_no_float(module: object) -> None:
    """No float literal and no true division in the task-path modules."""
    tree = ast.parse(inspect.getsource(module))  # type: ignore[arg-type]
    floats = [n for n in ast.walk(tree) if isinstance(n, ast.Constant) and isinstance(n.value, float)]
    divisions = [n for n in ast.walk(tree) if isinstance(n, ast.BinOp) and isinstance(n.op, ast.Div)]
    assert floats == [] and divisions == []


from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from firmware_model.e2e import p02_crc  # noqa: E402


@settings(max_examples=300, deadline=None)
@given(st.lists(st.lists(st.binary(max_size=8), max_size=3), min_size=1, max_size=12))
def test_random_payloads_never_raise_and_only_crc_correct_frames_are_used(cycles: list[list[bytes]]) -> None:
    layout = CONTRACT.frame("VCU_BrakeRequest")
    rx = RxChannel(layout, timeout_cycles=30)
    for payloads in cycles:
        r = rx.cycle(payloads)
        if r.valid:
            newest = [p for p in payloads if len(p) == 4 and p02_crc(p, layout.data_id_list) == p[0]]
            assert newest and r.values["BrakeRequest_ClampForce"] <= 50_000


def test_rate_allowance_comes_back_on_the_nominal_rate_after_a_burst() -> None:
    """A catch-up burst empties the bucket; on-rate frames refill it (1/16 frame per
    cycle), so a late frame much later is not cut off as if the burst were just now."""
    rx, tx = RxChannel(CONTRACT.frame("CORNER_ClampForce"), 3, burst_frames=3), force_tx()
    for deliver in [1] * 5 + [0, 0, 3] + [1] * 200 + [2, 0, 1]:
        r = rx.cycle([tx.frame({}).data for _ in range(deliver)])
        assert not r.rate_error, deliver
    assert rx.total_rate_errors == 0
    # right after a burst the slack is gone: the same late frame is cut off
    for deliver in (0, 0, 3, 2):
        r = rx.cycle([tx.frame({}).data for _ in range(deliver)])
    assert r.rate_error
