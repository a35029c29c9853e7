"""Every frame round-trips across every signal's full raw range; our integer packing
equals cantools encode/decode (scaling=False) on the real DBC."""

from __future__ import annotations

import cantools
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_model.com import TxChannel
from firmware_model.com_contract import DEFAULT_DBC_PATH, load_contract
from firmware_model.e2e import E2EStatus, P02Checker
from firmware_model.com import e2e_config

DB = cantools.database.load_file(DEFAULT_DBC_PATH, strict=True)
CONTRACT = load_contract()
NAMES = [f.name for f in CONTRACT.frames]


def raw_values(name: str, valid_only: bool) -> st.SearchStrategy[dict[str, int]]:
    layout = CONTRACT.frame(name)
    return st.fixed_dictionaries(
        {
            s.name: st.integers(s.valid_min, s.valid_max) if valid_only else st.integers(s.raw_min, s.raw_max)
            for s in layout.signals
        }
    )


@pytest.mark.parametrize("name", NAMES)
@settings(max_examples=150, deadline=None)
@given(data=st.data())
def test_full_raw_range_matches_cantools(name: str, data: st.DataObject) -> None:
    """Every representable raw value (also outside [min|max]): our pack == cantools
    encode, our unpack == cantools decode, and unpack(pack(x)) == x."""
    layout = CONTRACT.frame(name)
    values = data.draw(raw_values(name, valid_only=False))
    msg = DB.get_message_by_name(name)
    ours = bytes(layout.pack(values))
    assert ours == msg.encode(values, scaling=False, strict=False)
    assert layout.unpack(ours) == values
    assert msg.decode(ours, scaling=False, decode_choices=False) == values


@pytest.mark.parametrize("name", NAMES)
@settings(max_examples=100, deadline=None)
@given(data=st.data())
def test_valid_range_round_trips_with_e2e_and_strict_cantools(name: str, data: st.DataObject) -> None:
    """Values inside [min|max]: strict cantools accepts the protected frame and the
    receiver's E2E check accepts it with the same values."""
    layout = CONTRACT.frame(name)
    values = data.draw(raw_values(name, valid_only=True))
    tx = TxChannel(layout)
    frame = tx.frame(values)
    decoded = DB.get_message_by_name(name).decode(frame.data, scaling=False, decode_choices=False)
    DB.get_message_by_name(name).encode(decoded, scaling=False, strict=True)  # raises if out of range
    expected = dict(values, **{layout.counter_signal: 1, layout.crc_signal: frame.data[0]})
    assert decoded == expected
    assert P02Checker(e2e_config(layout)).check(frame.data) == E2EStatus.INITIAL
    assert layout.out_of_range(decoded) == ()


@pytest.mark.parametrize("name", NAMES)
def test_range_limits_are_the_dbc_min_max(name: str) -> None:
    msg = DB.get_message_by_name(name)
    layout = CONTRACT.frame(name)
    for sig in msg.signals:
        ours = layout.signal(sig.name)
        assert ours.valid_min * sig.scale == pytest.approx(sig.minimum)
        assert ours.valid_max * sig.scale == pytest.approx(sig.maximum)
        too_big = {s.name: 0 for s in layout.signals} | {sig.name: ours.valid_max + 1}
        if ours.valid_max < ours.raw_max:
            assert layout.out_of_range(too_big) == (sig.name,)
            with pytest.raises(cantools.database.EncodeError):
                msg.encode(too_big, scaling=False, strict=True)


def test_pack_refuses_values_outside_the_bit_field() -> None:
    layout = CONTRACT.frame("ECU_VoltageCmd")
    with pytest.raises(ValueError):
        layout.pack({"VoltageCmd_MotorVoltage": 32768})
    with pytest.raises(ValueError):
        layout.pack({"VoltageCmd_Counter": 16})


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("corner", ["raw_min", "raw_max", "valid_min", "valid_max"])
def test_range_corners_round_trip(name: str, corner: str) -> None:
    layout = CONTRACT.frame(name)
    msg = DB.get_message_by_name(name)
    values = {s.name: getattr(s, corner) for s in layout.signals}
    data = bytes(layout.pack(values))
    assert data == msg.encode(values, scaling=False, strict=False)
    assert layout.unpack(data) == values == msg.decode(data, scaling=False, decode_choices=False)
