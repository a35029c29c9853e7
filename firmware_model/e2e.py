"""AUTOSAR E2E profile 2 (E2E_P02Protect / E2E_P02Check), integers only.

Layout (every frame of dbc/emb.dbc): byte 0 = CRC, low nibble of byte 1 = counter
0..15 (wraps 15 -> 0), the rest is payload. The CRC is CRC-8H2F over bytes 1..N-1,
then over the one-byte Data ID ``DataIDList[counter]`` (the standard's chained call,
equal to one CRC over ``data[1:] + bytes([data_id])``). The 16-entry Data ID list of
each frame is a message attribute of the DBC (``E2E_DataIDList``).

Why profile 2 and not 1: CRC-8H2F detects every 1-, 2- and 3-bit error of an 8-byte
frame (SAE J1850 misses about 200 of the 41 664 3-bit errors per frame) and its
counter uses all 16 values.

Data IDs: the standard indexes a 16-entry DataIDList by the counter. A list whose
entries differ lets some corruptions of the counter nibble through, because the
receiver then checks against another Data ID (:func:`undetected_corruptions` counts
them for a list: even lists of distinct entries that let no 1- or 2-bit error through
let 68..570 of the 3-bit patterns per frame through). Every frame of this bus
therefore uses one Data ID for all 16 counter values (the CAN ID >> 4, distinct per
frame): every corruption of up to 3 bits of any frame is detected (checked
exhaustively by the tests), and a frame checked with another frame's Data ID never
passes (a one-byte difference is always detected).

Check state machine: exactly the standard's E2E_P02Check, with its status names and
codes. Per call the receiver's ``MaxDeltaCounter`` grows by one (saturating at 15);
after a valid frame it is reset to ``MaxDeltaCounterInit``. A call with no new frame
(``data=None``) returns NONEWDATA. The COM layer calls ``check`` once per received
frame and once per *missed reception slot* (a frame period without a frame), so
MaxDeltaCounter tracks the number of lost frames.

Parameters used on this bus (``E2EP02Config`` defaults, all frames):

* MaxDeltaCounterInit = 1: directly after a valid frame, counter deltas 1 (OK) and 2
  (OKSOMELOST) are accepted; every missed slot widens that by one.
* MaxNoNewOrRepeatedData = 2: after more than 2 consecutive slots without new data
  (or repeats), the next frame is SYNC (not usable) and the counter re-synchronises.
* SyncCounterInit = 1: one more SYNC frame after that (so a long gap costs two
  frames), and a WRONGSEQUENCE re-synchronises to the received counter and is
  followed by one SYNC frame.

Usable data (what the COM layer passes on): OK, OKSOMELOST and INITIAL (the first
frame ever, CRC correct). This is AUTOSAR's E2E_P02MapStatusToSM with
ProfileBehavior = FALSE (legacy); SYNC, REPEATED, WRONGSEQUENCE, WRONGCRC and
NONEWDATA are not usable.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from enum import IntEnum

from firmware_model.crc import _TABLE_H2F, crc8_h2f_linear, crc_register

COUNTER_MAX = 15
DATA_ID_LIST_LEN = 16


class E2EStatus(IntEnum):
    """E2E_P02CheckStatusType, with the standard's codes."""

    OK = 0x00
    NONEWDATA = 0x01
    WRONGCRC = 0x02
    SYNC = 0x03
    INITIAL = 0x04
    REPEATED = 0x08
    OKSOMELOST = 0x20
    WRONGSEQUENCE = 0x40


#: Statuses whose data the receiver may use (legacy E2E_P02MapStatusToSM -> E2E_P_OK).
USABLE_STATUSES = frozenset({E2EStatus.OK, E2EStatus.OKSOMELOST, E2EStatus.INITIAL})
#: Statuses that mean a frame arrived but was rejected as erroneous.
ERROR_STATUSES = frozenset({E2EStatus.WRONGCRC, E2EStatus.REPEATED, E2EStatus.WRONGSEQUENCE})


@dataclass(frozen=True)
class E2EP02Config:
    """E2E_P02ConfigType (+ the receiver's init values). Lengths in bytes."""

    data_id_list: tuple[int, ...]
    length_bytes: int
    max_delta_counter_init: int = 1
    max_no_new_or_repeated_data: int = 2
    sync_counter_init: int = 1

    def __post_init__(self) -> None:
        if len(self.data_id_list) != DATA_ID_LIST_LEN:
            raise ValueError(f"DataIDList needs 16 entries, got {len(self.data_id_list)}")
        if any(not 0 <= d <= 0xFF for d in self.data_id_list):
            raise ValueError("DataIDList entries must be bytes 0..255")
        if not 2 <= self.length_bytes <= 8:
            raise ValueError(f"profile 2 on classic CAN needs 2..8 bytes, got {self.length_bytes}")
        if not 0 <= self.max_delta_counter_init <= COUNTER_MAX:
            raise ValueError("MaxDeltaCounterInit must be 0..15")
        if not 0 <= self.max_no_new_or_repeated_data <= 14:
            raise ValueError("MaxNoNewOrRepeatedData must be 0..14")
        if not 0 <= self.sync_counter_init <= COUNTER_MAX:
            raise ValueError("SyncCounterInit must be 0..15")


def p02_crc(data: bytes | bytearray, data_id_list: tuple[int, ...]) -> int:
    """Profile 2 CRC of a frame: CRC-8H2F over data[1:], then DataIDList[counter]."""
    reg = crc_register(_TABLE_H2F, data[1:], 0xFF)
    return _TABLE_H2F[reg ^ data_id_list[data[1] & 0x0F]] ^ 0xFF


class P02Protector:
    """E2E_P02Protect: the sender side. The counter starts at 0 and is incremented
    before each frame is protected, so the first frame carries counter 1."""

    def __init__(self, config: E2EP02Config) -> None:
        self.config = config
        self.counter = 0

    def protect(self, data: bytearray) -> None:
        """Write counter (byte 1 low nibble) and CRC (byte 0) into ``data`` in place."""
        if len(data) != self.config.length_bytes:
            raise ValueError(f"frame of {len(data)} bytes, config says {self.config.length_bytes}")
        self.counter = 0 if self.counter >= COUNTER_MAX else self.counter + 1
        data[1] = (data[1] & 0xF0) | self.counter
        data[0] = p02_crc(data, self.config.data_id_list)


class P02Checker:
    """E2E_P02Check: the receiver side (E2E_P02CheckStateType inside)."""

    def __init__(self, config: E2EP02Config) -> None:
        self.config = config
        self.last_valid_counter = 0
        self.max_delta_counter = 0
        self.wait_for_first_data = True
        self.lost_data = 0
        self.status = E2EStatus.NONEWDATA
        self.no_new_or_repeated_data_counter = 0
        self.sync_counter = 0

    def check(self, data: bytes | bytearray | None) -> E2EStatus:
        """Check one reception slot: ``data`` is the frame, or None when none arrived.

        A frame of the wrong length is the caller's error (ValueError); the COM layer
        drops such frames before E2E.
        """
        cfg = self.config
        if self.max_delta_counter < COUNTER_MAX:
            self.max_delta_counter += 1
        if data is None:
            if self.no_new_or_repeated_data_counter < 14:
                self.no_new_or_repeated_data_counter += 1
            self.status = E2EStatus.NONEWDATA
            return self.status
        if len(data) != cfg.length_bytes:
            raise ValueError(f"frame of {len(data)} bytes, config says {cfg.length_bytes}")
        counter = data[1] & 0x0F
        if p02_crc(data, cfg.data_id_list) != data[0]:
            self.status = E2EStatus.WRONGCRC
            return self.status
        if self.wait_for_first_data:
            self.wait_for_first_data = False
            self.max_delta_counter = cfg.max_delta_counter_init
            self.last_valid_counter = counter
            self.status = E2EStatus.INITIAL
            return self.status
        delta = (counter - self.last_valid_counter) & 0x0F
        if delta == 0:
            if self.no_new_or_repeated_data_counter < 14:
                self.no_new_or_repeated_data_counter += 1
            self.status = E2EStatus.REPEATED
        elif delta <= self.max_delta_counter:
            self.max_delta_counter = cfg.max_delta_counter_init
            self.last_valid_counter = counter
            self.lost_data = delta - 1
            self._accept(E2EStatus.OK if delta == 1 else E2EStatus.OKSOMELOST)
        else:
            self.no_new_or_repeated_data_counter = 0
            self.sync_counter = cfg.sync_counter_init
            if self.sync_counter > 0:
                self.max_delta_counter = cfg.max_delta_counter_init
                self.last_valid_counter = counter
            self.status = E2EStatus.WRONGSEQUENCE
        return self.status

    def _accept(self, status: E2EStatus) -> None:
        cfg = self.config
        if self.no_new_or_repeated_data_counter <= cfg.max_no_new_or_repeated_data:
            self.no_new_or_repeated_data_counter = 0
            if self.sync_counter > 0:
                self.sync_counter -= 1
                self.status = E2EStatus.SYNC
            else:
                self.status = status
        else:
            self.no_new_or_repeated_data_counter = 0
            self.sync_counter = cfg.sync_counter_init
            self.status = E2EStatus.SYNC


def undetected_corruptions(
    data_id_list: tuple[int, ...], length_bytes: int, max_weight: int = 2
) -> list[tuple[int, tuple[int, ...]]]:
    """Every bit-flip pattern of up to ``max_weight`` bits that a profile-2 CRC check
    lets through, as (counter of the original frame, flipped bit positions).

    Bit position b is bit b % 8 of byte b // 8 (the CRC byte is byte 0). The CRC is
    affine, so whether a pattern passes depends only on the pattern and, through the
    Data ID, on the original counter; the payload does not matter. This is the
    algebraic form of the exhaustive test (which flips real frames).
    """
    n_bits = 8 * length_bytes
    missed: list[tuple[int, tuple[int, ...]]] = []
    for weight in range(1, max_weight + 1):
        for bits in itertools.combinations(range(n_bits), weight):
            err = bytearray(length_bytes)
            for b in bits:
                err[b // 8] ^= 1 << (b % 8)
            for counter in range(DATA_ID_LIST_LEN):
                id_diff = data_id_list[counter] ^ data_id_list[counter ^ (err[1] & 0x0F)]
                syndrome = crc8_h2f_linear(bytes(err[1:]) + bytes([id_diff]))
                if syndrome == err[0]:
                    missed.append((counter, bits))
    return missed
