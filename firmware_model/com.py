"""The COM layer: raw integers in and out, E2E per frame, range checks, timeouts.

One :class:`Com` instance serves one node. Per task cycle (1 ms) the node calls
:meth:`Com.receive` once with every frame that arrived since the previous cycle, and
:meth:`Com.transmit` for every frame it sends. Everything is integer: payloads are
packed and unpacked with the bit operations of :class:`~firmware_model.frames.FrameLayout`.

Receive path of one frame type (an :class:`RxChannel`), per cycle:

0. Receive-rate check (only for channels given a ``burst_frames`` limit B): a leaky
   bucket in integer units of 1/16 task cycle (``RATE_UNITS_PER_CYCLE``). Each frame
   costs ``period_cycles`` x 16; the allowance refills by 17 per cycle
   (``RATE_REFILL_UNITS``: a sender up to 6.25 % faster than its nominal period is
   tolerated, and an on-rate channel earns its slack back after a burst) up to the cap
   B x ``period_cycles`` x 16, where it starts. A cycle whose frames cost more than the
   allowance (a babbling node, a flood) -> *none* of this cycle's frames of the
   identifier is used or E2E-checked (``rate_error``, counted in
   ``total_rate_errors``), the allowance drops to 0, and the cycle counts as a missed
   reception slot, exactly like a cycle without a frame. So a sender on its nominal
   rate may deliver up to B frames in one cycle (jitter, the catch-up after a
   stall), while anything faster than the nominal rate for more than B frames is
   cut off: a persistent flood can only age the channel into its timeout, never feed
   it (a random payload passes CRC and counter window about 1 in 2048 times).
   B = 1 is the strict rule "more than one frame per period in a cycle -> none used".
1. Frames of the wrong length are dropped and counted (``length_errors``) before E2E.
2. Each remaining frame goes through the E2E profile 2 check (:mod:`firmware_model.e2e`).
   When no frame arrived, the check is called with "no new data" once per *missed
   reception slot*: every ``period_cycles`` cycles (the frame's GenMsgCycleTime / 1 ms)
   without a frame. So MaxDeltaCounter grows with the frames actually lost.
3. A frame with a usable status (OK, OKSOMELOST, INITIAL) is unpacked and every signal
   is range checked against the DBC's [min|max]; one signal out of range makes the
   whole frame invalid (``range_error``). A frame whose CRC is right but whose counter
   makes it unusable (REPEATED, WRONGSEQUENCE, SYNC) is unpacked and range checked
   too. The raw values of every frame of the cycle with a right CRC, length and range,
   usable or refused for its counter, are reported as ``crc_valid_values`` (in order
   of arrival): the receiver may act on them only in the safe direction (the corner
   stops the motor when any of them says DriveEnable 0), never as a valid frame.
4. ``cycles_since_valid`` counts task cycles since the last valid frame (0 = a valid
   frame this cycle). ``timed_out`` is ``cycles_since_valid >= timeout_cycles``. At
   start-up nothing has been received yet, so the channel starts timed out.

The :class:`RxResult` of a cycle carries the standard E2E status of the last check of
the cycle plus these COM-level facts; the newest valid frame's raw values are in
``values`` (None when no valid frame arrived this cycle).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass

from firmware_model.com_contract import TASK_PERIOD_MS, Contract
from firmware_model.e2e import (
    ERROR_STATUSES,
    USABLE_STATUSES,
    E2EP02Config,
    E2EStatus,
    P02Checker,
    P02Protector,
)
from firmware_model.frames import CanFrame, FrameLayout

_AGE_CAP = 1_000_000


def e2e_config(layout: FrameLayout) -> E2EP02Config:
    """The E2E profile 2 configuration of a frame (Data IDs from the DBC)."""
    return E2EP02Config(data_id_list=layout.data_id_list, length_bytes=layout.dlc)


#: receive-rate bucket (step 0): units per task cycle, and the refill per cycle
#: (17/16: senders up to 6.25 % fast pass; int32-safe for any period and B)
RATE_UNITS_PER_CYCLE = 16
RATE_REFILL_UNITS = 17

#: E2E statuses of a frame whose CRC matched but whose counter made it unusable
_SEQUENCE_STATUSES = frozenset({E2EStatus.REPEATED, E2EStatus.WRONGSEQUENCE, E2EStatus.SYNC})

@dataclass(frozen=True, slots=True)
class RxResult:
    """What one frame type delivered in one task cycle."""

    name: str
    status: E2EStatus  # last E2E check of this cycle (NONEWDATA if none was needed)
    values: dict[str, int] | None  # raw signals of the newest valid frame this cycle
    frames: int  # frames of this type received this cycle
    e2e_error: bool  # a frame this cycle was WRONGCRC, REPEATED or WRONGSEQUENCE
    range_error: bool  # a usable frame this cycle had a signal outside [min|max]
    length_errors: int  # frames of this type dropped for a wrong DLC this cycle
    cycles_since_valid: int
    timed_out: bool
    rate_error: bool = False  # receive rate exceeded (see step 0): none of them used
    # raw signals of every frame this cycle with a right CRC, length and range, usable
    # or refused for its counter (REPEATED, WRONGSEQUENCE, SYNC), in arrival order (step 3)
    crc_valid_values: tuple[dict[str, int], ...] = ()

    @property
    def valid(self) -> bool:
        return self.values is not None

    @property
    def invalid_frame(self) -> bool:
        """A frame arrived but was rejected (E2E error, range, length or receive rate)."""
        return self.e2e_error or self.range_error or self.length_errors > 0 or self.rate_error


class RxChannel:
    """The receive side of one frame type (E2E state, timeout counter)."""

    def __init__(
        self, layout: FrameLayout, timeout_cycles: int, burst_frames: int | None = None
    ) -> None:
        if timeout_cycles < 1:
            raise ValueError(f"{layout.name}: timeout must be >= 1 cycle")
        if burst_frames is not None and burst_frames < 1:
            raise ValueError(f"{layout.name}: burst_frames must be >= 1")
        self.layout = layout
        self.period_cycles = max(1, layout.cycle_time_ms // TASK_PERIOD_MS)
        self.burst_frames = burst_frames  # None: no receive-rate check
        # receive-rate allowance in 1/16 task cycles (step 0); its cap; a frame's cost
        self.rate_cost_units = self.period_cycles * RATE_UNITS_PER_CYCLE
        self.rate_cap_units = 0 if burst_frames is None else burst_frames * self.rate_cost_units
        self.rate_allowance_units = self.rate_cap_units
        self.timeout_cycles = timeout_cycles
        self.checker = P02Checker(e2e_config(layout))
        self.cycles_since_valid = timeout_cycles
        self.cycles_without_frame = 0
        self.last_values: dict[str, int] | None = None
        self.total_frames = 0
        self.total_valid = 0
        self.total_e2e_errors = 0
        self.total_range_errors = 0
        self.total_length_errors = 0
        self.total_rate_errors = 0

    def cycle(self, payloads: list[bytes]) -> RxResult:
        """Process one task cycle with the payloads of this type that arrived in it."""
        layout = self.layout
        dlc = layout.dlc
        status = E2EStatus.NONEWDATA
        values = None
        e2e_error = range_error = False
        length_errors = 0
        checked = 0
        rate_error = False
        crc_valid: list[dict[str, int]] = []
        if self.burst_frames is not None:
            allowance = min(self.rate_allowance_units + RATE_REFILL_UNITS, self.rate_cap_units)
            cost = len(payloads) * self.rate_cost_units
            rate_error = cost > allowance
            self.rate_allowance_units = 0 if rate_error else allowance - cost
        for data in () if rate_error else payloads:
            if len(data) != dlc:
                length_errors += 1
                continue
            checked += 1
            status = self.checker.check(data)
            if status in USABLE_STATUSES:
                raw = layout.unpack(data)
                if layout.out_of_range(raw):
                    range_error = True
                else:
                    values = raw
                    crc_valid.append(raw)
            else:
                if status in ERROR_STATUSES:
                    e2e_error = True
                if status in _SEQUENCE_STATUSES:
                    raw = layout.unpack(data)
                    if not layout.out_of_range(raw):
                        crc_valid.append(raw)
        if checked:
            self.cycles_without_frame = 0
        else:
            self.cycles_without_frame += 1
            if self.cycles_without_frame % self.period_cycles == 0:
                status = self.checker.check(None)
        if values is not None:
            self.cycles_since_valid = 0
            self.last_values = values
            self.total_valid += 1
        elif self.cycles_since_valid < _AGE_CAP:
            self.cycles_since_valid += 1
        self.total_frames += len(payloads)
        self.total_e2e_errors += e2e_error
        self.total_range_errors += range_error
        self.total_length_errors += length_errors
        self.total_rate_errors += rate_error
        return RxResult(
            layout.name, status, values, len(payloads), e2e_error, range_error,
            length_errors, self.cycles_since_valid,
            self.cycles_since_valid >= self.timeout_cycles, rate_error, tuple(crc_valid),
        )


class TxChannel:
    """The send side of one frame type: pack raw signals, apply E2E protection."""

    def __init__(self, layout: FrameLayout) -> None:
        self.layout = layout
        self.protector = P02Protector(e2e_config(layout))

    def frame(self, raw: Mapping[str, int]) -> CanFrame:
        """A protected frame; CRC and counter signals in ``raw`` are overwritten."""
        data = self.layout.pack(raw)
        self.protector.protect(data)
        return CanFrame(self.layout.frame_id, bytes(data))


class Com:
    """The COM layer of one node: receive channels with timeouts, transmit channels."""

    def __init__(
        self,
        contract: Contract,
        rx_timeouts: Mapping[str, int],
        tx: Iterable[str],
        rx_burst_frames: Mapping[str, int] | None = None,
    ) -> None:
        """``rx_burst_frames``: per receive frame name, the receive-rate check's burst
        limit B (module docstring, step 0); frames not named there are not checked."""
        self.contract = contract
        limits = dict(rx_burst_frames or {})
        unknown = set(limits) - set(rx_timeouts)
        if unknown:
            raise ValueError(f"rx_burst_frames for frames not received: {sorted(unknown)}")
        self.rx = {
            name: RxChannel(contract.frame(name), t, limits.get(name)) for name, t in rx_timeouts.items()
        }
        self.tx = {name: TxChannel(contract.frame(name)) for name in tx}
        self._rx_by_id = {ch.layout.frame_id: ch for ch in self.rx.values()}
        self.ignored_frames = 0

    def receive(self, frames: Iterable[CanFrame]) -> dict[str, RxResult]:
        """One task cycle of reception: every frame that arrived since the last call."""
        buckets: dict[int, list[bytes]] = {fid: [] for fid in self._rx_by_id}
        for frame in frames:
            bucket = buckets.get(frame.arbitration_id)
            if bucket is None:
                self.ignored_frames += 1
            else:
                bucket.append(frame.data)
        return {ch.layout.name: ch.cycle(buckets[fid]) for fid, ch in self._rx_by_id.items()}

    def transmit(self, name: str, raw: Mapping[str, int]) -> CanFrame:
        """Pack and protect one frame of type ``name`` from raw signal values."""
        return self.tx[name].frame(raw)
