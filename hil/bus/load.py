"""Bus load of the cyclic frames of a DBC on classic CAN, worst-case bit stuffing.

Frame length of a classic CAN data frame with an 11-bit identifier and n data bytes
(Davis, Burns, Bril, Lukkien 2007, "CAN schedulability analysis: refuted, revisited
and revised", eq. 1 with g = 34):

* unstuffed bits: 1 SOF + 11 ID + RTR + IDE + r0 + 4 DLC + 8n data + 15 CRC
  + CRC delimiter + ACK slot + ACK delimiter + 7 EOF + 3 intermission = 47 + 8n;
* the stuffed region (SOF .. CRC) is 34 + 8n bits; a stuff bit follows every 5 equal
  bits and itself starts the next run, so at most floor((34 + 8n - 1) / 4) stuff bits;
* worst case: 47 + 8n + floor((33 + 8n) / 4) bits, e.g. 95 bits for n = 4 and 135
  bits for n = 8 (at 500 kbit/s: 190 us and 270 us).

Load of a frame = its worst-case bit time / its cycle time; the bus load is the sum
(the 3 bits of intermission are counted as the bus is not available during them).
For a 29-bit identifier the formula uses g = 54 and 67 + 8n bits.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

from firmware_model.com_contract import Contract

LOAD_LIMIT = 0.5


def frame_bits(dlc: int, extended: bool = False, stuffing: bool = True) -> int:
    """Bits on the wire of one classic data frame; worst-case stuffing if ``stuffing``."""
    if not 0 <= dlc <= 8:
        raise ValueError(f"classic CAN DLC 0..8 expected, got {dlc}")
    g, overhead = (54, 67) if extended else (34, 47)
    bits = overhead + 8 * dlc
    if stuffing:
        bits += (g + 8 * dlc - 1) // 4
    return bits


@dataclass(frozen=True)
class FrameLoad:
    name: str
    frame_id: int
    dlc: int
    cycle_time_ms: int
    bits_nominal: int
    bits_worst: int
    time_worst_us: float
    load_worst: float  # fraction of the bus, 0..1


@dataclass(frozen=True)
class BusLoad:
    baudrate: int
    frames: tuple[FrameLoad, ...]

    @property
    def total_worst(self) -> float:
        return sum(f.load_worst for f in self.frames)

    @property
    def total_nominal(self) -> float:
        return sum(f.bits_nominal / self.baudrate / (f.cycle_time_ms * 1e-3) for f in self.frames)

    def as_dict(self) -> dict[str, object]:
        return {
            "baudrate_bit_s": self.baudrate,
            "frames": [asdict(f) for f in self.frames],
            "total_load_worst": self.total_worst,
            "total_load_no_stuffing": self.total_nominal,
            "limit": LOAD_LIMIT,
            "within_limit": self.total_worst < LOAD_LIMIT,
        }


def bus_load(contract: Contract, baudrate: int | None = None) -> BusLoad:
    """Worst-case load of every cyclic frame of ``contract`` (11-bit IDs, classic CAN)."""
    rate = baudrate if baudrate is not None else contract.baudrate
    loads = []
    for f in sorted(contract.frames, key=lambda f: f.frame_id):
        worst = frame_bits(f.dlc)
        time_s = worst / rate
        loads.append(
            FrameLoad(
                name=f.name,
                frame_id=f.frame_id,
                dlc=f.dlc,
                cycle_time_ms=f.cycle_time_ms,
                bits_nominal=frame_bits(f.dlc, stuffing=False),
                bits_worst=worst,
                time_worst_us=time_s * 1e6,
                load_worst=time_s / (f.cycle_time_ms * 1e-3),
            )
        )
    return BusLoad(baudrate=rate, frames=tuple(loads))
