"""E2E profile 2: protection, every check status, and exhaustive corruption detection."""

from __future__ import annotations

import copy
import itertools

import pytest
from cantools.autosar.end_to_end import compute_profile2_crc
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_model.com import e2e_config
from firmware_model.crc import crc8_h2f_linear
from firmware_model.com_contract import load_contract
from firmware_model.e2e import (
    USABLE_STATUSES,
    E2EP02Config,
    E2EStatus as S,
    P02Checker,
    P02Protector,
    p02_crc,
    undetected_corruptions,
)

VARYING_IDS = (0x13, 0x8D, 0x62, 0xB6, 0x3D, 0x6D, 0x5C, 0x08, 0x64, 0x5A, 0xE4, 0xD3, 0x69, 0x2D, 0x10, 0x87)


def cfg(length: int = 4, data_ids: tuple[int, ...] = (0x0A,) * 16) -> E2EP02Config:
    return E2EP02Config(data_id_list=data_ids, length_bytes=length)


def frame_with_counter(config: E2EP02Config, counter: int, payload: bytes | None = None) -> bytes:
    data = bytearray(payload if payload is not None else bytes(config.length_bytes))
    data[1] = (data[1] & 0xF0) | counter
    data[0] = p02_crc(data, config.data_id_list)
    return bytes(data)


def test_protect_counts_from_1_and_wraps_after_15() -> None:
    prot = P02Protector(cfg())
    counters = []
    for _ in range(18):
        data = bytearray(4)
        prot.protect(data)
        counters.append(data[1] & 0x0F)
    assert counters == [*range(1, 16), 0, 1, 2]


@given(st.binary(min_size=4, max_size=4), st.integers(0, 15), st.integers(0, 255))
def test_crc_matches_cantools_profile2(payload: bytes, counter: int, data_id: int) -> None:
    config = cfg(data_ids=(data_id,) * 16)
    data = frame_with_counter(config, counter, payload)
    assert data[0] == compute_profile2_crc(data, data_id)


def test_crc_uses_the_data_id_of_the_counter() -> None:
    config = cfg(data_ids=VARYING_IDS)
    for counter in range(16):
        data = frame_with_counter(config, counter, b"\x00\x00\x12\x34")
        assert data[0] == compute_profile2_crc(data, VARYING_IDS[counter])


def test_protect_keeps_high_nibble_of_byte_1() -> None:
    data = bytearray(b"\x00\xa0\x01\x02")
    P02Protector(cfg()).protect(data)
    assert data[1] == 0xA1


def run(checker: P02Checker, counters: list[int | None], config: E2EP02Config) -> list[S]:
    return [checker.check(None if c is None else frame_with_counter(config, c)) for c in counters]


def test_status_sequence_initial_ok_repeated_somelost() -> None:
    config = cfg()
    got = run(P02Checker(config), [3, 4, 4, 6, 7], config)
    assert got == [S.INITIAL, S.OK, S.REPEATED, S.OKSOMELOST, S.OK]


def test_no_new_data_widens_the_accepted_delta() -> None:
    config = cfg()
    # after 2 missed slots, a delta of 4 is still OKSOMELOST (MaxDeltaCounter 1 + 3 calls)
    assert run(P02Checker(config), [1, None, None, 5], config) == [S.INITIAL, S.NONEWDATA, S.NONEWDATA, S.OKSOMELOST]
    # without missed slots, a delta of 3 is a wrong sequence
    assert run(P02Checker(config), [1, 2, 5], config)[-1] == S.WRONGSEQUENCE


def test_wrong_sequence_resyncs_then_sync_then_ok() -> None:
    config = cfg()
    assert run(P02Checker(config), [1, 2, 9, 10, 11], config) == [S.INITIAL, S.OK, S.WRONGSEQUENCE, S.SYNC, S.OK]


def test_long_gap_gives_two_sync_frames() -> None:
    config = cfg()
    got = run(P02Checker(config), [1, None, None, None, 5, 6, 7], config)
    assert got == [S.INITIAL, S.NONEWDATA, S.NONEWDATA, S.NONEWDATA, S.SYNC, S.SYNC, S.OK]


def test_repeated_frames_count_toward_no_new_data_and_start_the_sync_run() -> None:
    """SWS_E2E_00146: a REPEATED frame increments NoNewOrRepeatedDataCounter like a
    NONEWDATA slot. Three repeats exceed MaxNoNewOrRepeatedData (2): the next new frame
    is SYNC, one more SYNC (SyncCounterInit 1), then OK. Two repeats do not."""
    config = cfg()
    got = run(P02Checker(config), [1, 1, 1, 1, 2, 3, 4], config)
    assert got == [S.INITIAL, S.REPEATED, S.REPEATED, S.REPEATED, S.SYNC, S.SYNC, S.OK]
    got = run(P02Checker(config), [1, 1, 1, 2, 3], config)
    assert got == [S.INITIAL, S.REPEATED, S.REPEATED, S.OK, S.OK]
    # repeats and empty slots add up in the same counter: 2 + 1 > 2
    got = run(P02Checker(config), [1, 1, 1, None, 2, 3, 4], config)
    assert got == [S.INITIAL, S.REPEATED, S.REPEATED, S.NONEWDATA, S.SYNC, S.SYNC, S.OK]


def test_counter_wraps_15_to_0_as_ok() -> None:
    config = cfg()
    assert run(P02Checker(config), [14, 15, 0, 1], config) == [S.INITIAL, S.OK, S.OK, S.OK]


def test_wrong_crc_and_state_unchanged() -> None:
    config = cfg()
    checker = P02Checker(config)
    checker.check(frame_with_counter(config, 1))
    bad = bytearray(frame_with_counter(config, 2))
    bad[3] ^= 0x01
    assert checker.check(bytes(bad)) == S.WRONGCRC
    assert checker.check(frame_with_counter(config, 2)) == S.OK


def test_wrong_length_is_a_caller_error() -> None:
    with pytest.raises(ValueError):
        P02Checker(cfg()).check(b"\x00\x00\x00")


def test_config_validation() -> None:
    with pytest.raises(ValueError):
        E2EP02Config(data_id_list=(1,) * 15, length_bytes=4)
    with pytest.raises(ValueError):
        E2EP02Config(data_id_list=(1,) * 16, length_bytes=9)
    with pytest.raises(ValueError):
        E2EP02Config(data_id_list=(256,) * 16, length_bytes=4)


@settings(max_examples=100)
@given(st.lists(st.one_of(st.none(), st.integers(0, 15)), min_size=1, max_size=40))
def test_a_repeated_frame_is_never_usable(counters: list[int | None]) -> None:
    """Whatever the sequence: a frame with the counter of the previous frame is never
    usable, and NONEWDATA comes exactly for the empty slots."""
    config = cfg()
    checker = P02Checker(config)
    previous = None
    for c in counters:
        status = checker.check(None if c is None else frame_with_counter(config, c))
        assert (status == S.NONEWDATA) == (c is None)
        if c is not None:
            if c == previous:
                assert status == S.REPEATED
            previous = c


def test_varying_data_ids_let_counter_corruptions_through() -> None:
    """Why the bus uses one Data ID per frame: a varying list is weaker (3-bit)."""
    assert undetected_corruptions(VARYING_IDS, 8, max_weight=2) == []
    assert len(undetected_corruptions(VARYING_IDS, 4, max_weight=3)) > 0
    assert undetected_corruptions((0x0C,) * 16, 4, max_weight=3) == []


def test_a_bad_data_id_list_is_found() -> None:
    # odd counters' Data ID = the syndrome of flipping counter bit 0: that flip passes
    d = crc8_h2f_linear(b"\x01\x00\x00")
    bad = tuple(0x00 if c % 2 == 0 else d for c in range(16))
    missed = undetected_corruptions(bad, 4, max_weight=1)
    assert (0, (8,)) in missed and (1, (8,)) in missed


CONTRACT = load_contract()


@pytest.mark.parametrize("frame", [f.name for f in CONTRACT.frames])
def test_every_1_and_2_bit_corruption_of_every_frame_is_rejected(frame: str) -> None:
    """Exhaustive (issue 7): all 16 counter values, all 1- and 2-bit flips, run through
    the real check state machine after a valid predecessor frame."""
    layout = CONTRACT.frame(frame)
    config = e2e_config(layout)
    n_bits = 8 * layout.dlc
    payload = bytes((0x5A + 37 * i) & 0xFF for i in range(layout.dlc))
    patterns = [p for w in (1, 2) for p in itertools.combinations(range(n_bits), w)]
    accepted = 0
    for counter in range(16):
        primed = P02Checker(config)
        primed.check(frame_with_counter(config, (counter - 1) & 0x0F, payload))
        good = frame_with_counter(config, counter, payload)
        assert copy.copy(primed).check(good) == S.OK
        for bits in patterns:
            bad = bytearray(good)
            for b in bits:
                bad[b // 8] ^= 1 << (b % 8)
            status = copy.copy(primed).check(bytes(bad))
            accepted += status != S.WRONGCRC
    assert accepted == 0
    assert len(patterns) == n_bits + n_bits * (n_bits - 1) // 2


@pytest.mark.parametrize("frame", [f.name for f in CONTRACT.frames])
def test_no_3_bit_corruption_of_any_frame_passes_the_crc(frame: str) -> None:
    layout = CONTRACT.frame(frame)
    assert undetected_corruptions(layout.data_id_list, layout.dlc, max_weight=3) == []
