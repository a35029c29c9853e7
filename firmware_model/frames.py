"""CAN frames and integer signal layouts: the per-cycle packing, bit operations only.

A :class:`FrameLayout` is built once at start-up from the DBC
(:func:`firmware_model.com_contract.load_contract`); after that, :meth:`FrameLayout.pack`
and :meth:`FrameLayout.unpack` turn raw signal integers into payload bytes and back
with shifts and masks: no floats, no cantools in the task path.

Signals are Intel (little-endian) bit fields: ``start_bit`` is the LSB's position in
the payload read as one little-endian integer. Raw values are the integers on the bus
(two's complement for signed signals); ``valid_min..valid_max`` is the DBC's
[min|max] range converted to raw, which the COM layer range-checks.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

MAX_CLASSIC_DLC = 8
MAX_STANDARD_ID = 0x7FF


@dataclass(frozen=True)
class CanFrame:
    """One classic CAN data frame with an 11-bit identifier (no bus metadata)."""

    arbitration_id: int
    data: bytes

    def __post_init__(self) -> None:
        if not 0 <= self.arbitration_id <= MAX_STANDARD_ID:
            raise ValueError(f"11-bit identifier expected, got {self.arbitration_id:#x}")
        if len(self.data) > MAX_CLASSIC_DLC:
            raise ValueError(f"classic CAN carries at most 8 bytes, got {len(self.data)}")
        if not isinstance(self.data, bytes):
            object.__setattr__(self, "data", bytes(self.data))


@dataclass(frozen=True)
class SignalLayout:
    """An Intel bit field: raw = (payload >> start_bit) & mask, sign-extended if signed."""

    name: str
    start_bit: int
    length: int
    is_signed: bool
    valid_min: int
    valid_max: int
    choices: Mapping[int, str] = field(default_factory=dict)

    @property
    def raw_min(self) -> int:
        """Smallest representable raw value of the bit field."""
        return -(1 << (self.length - 1)) if self.is_signed else 0

    @property
    def raw_max(self) -> int:
        """Largest representable raw value of the bit field."""
        return (1 << (self.length - 1)) - 1 if self.is_signed else (1 << self.length) - 1

    def is_valid(self, raw: int) -> bool:
        return self.valid_min <= raw <= self.valid_max


@dataclass(frozen=True)
class FrameLayout:
    """One frame of the contract: identifier, DLC, cycle, sender and signal fields."""

    name: str
    frame_id: int
    dlc: int
    cycle_time_ms: int
    sender: str
    signals: tuple[SignalLayout, ...]
    data_id_list: tuple[int, ...]
    crc_signal: str
    counter_signal: str

    def __post_init__(self) -> None:
        # (name, shift, mask, sign bit or 0) per signal, for the per-cycle path
        fields = []
        for sig in self.signals:
            mask = (1 << sig.length) - 1
            sign = (1 << (sig.length - 1)) if sig.is_signed else 0
            fields.append((sig.name, sig.start_bit, mask, sign))
        object.__setattr__(self, "_fields", tuple(fields))
        object.__setattr__(self, "_by_name", {s.name: s for s in self.signals})

    def signal(self, name: str) -> SignalLayout:
        return self._by_name[name]  # type: ignore[attr-defined]

    @property
    def signal_names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.signals)

    def pack(self, raw: Mapping[str, int]) -> bytearray:
        """Payload of ``dlc`` bytes from raw signal values; missing signals are 0.

        Raises ValueError when a value does not fit its bit field (never wraps).
        """
        word = 0
        for name, shift, mask, sign in self._fields:  # type: ignore[attr-defined]
            value = raw.get(name, 0)
            if sign:
                if not -sign <= value < sign:
                    raise ValueError(f"{self.name}.{name}: {value} outside the signed bit field")
                value &= mask
            elif not 0 <= value <= mask:
                raise ValueError(f"{self.name}.{name}: {value} outside the unsigned bit field")
            word |= value << shift
        return bytearray(word.to_bytes(self.dlc, "little"))

    def unpack(self, data: bytes | bytearray) -> dict[str, int]:
        """Raw signal values of a payload (which must be ``dlc`` bytes long)."""
        word = int.from_bytes(data, "little")
        out: dict[str, int] = {}
        for name, shift, mask, sign in self._fields:  # type: ignore[attr-defined]
            value = (word >> shift) & mask
            if sign and value & sign:
                value -= sign << 1
            out[name] = value
        return out

    def out_of_range(self, raw: Mapping[str, int]) -> tuple[str, ...]:
        """Names of the signals whose raw value lies outside the DBC's [min|max]."""
        return tuple(s.name for s in self.signals if not s.valid_min <= raw[s.name] <= s.valid_max)
