"""Raw-integer scalings of the physical quantities that cross the ECU boundary.

This is the one place where a CAN signal's LSB is tied to a physical unit. The ECU's
task path works on the raw integers only; floats appear only at the edges (the plant,
the float reference, plots). ``dbc/emb.dbc`` must use exactly these factors; a test
cross-checks the two.

Quantity                  raw type   LSB        representable            valid (range check)
------------------------  ---------  ---------  -----------------------  --------------------
clamp force (req. & meas) uint16     1 N        0 .. 65 535 N            0 .. 50 000 N
clamp-force error         int32      1 N        -2^31 .. 2^31-1 N         saturated to the
                                                                         fuzzy input universe
motor voltage command     int16      0.01 V     -327.68 .. 327.67 V      -24.00 .. +24.00 V

Rounding from physical to raw: round half away from zero (``physical_to_raw``).
Overflow: saturate to the representable range (never wrap).
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class RawScaling:
    """A linear raw <-> physical mapping: physical = raw * lsb (offset 0)."""

    name: str
    unit: str
    lsb: float
    raw_min: int
    raw_max: int
    valid_min: int
    valid_max: int

    def to_physical(self, raw: int) -> float:
        """Physical value of ``raw`` (no range check)."""
        return raw * self.lsb

    def physical_to_raw(self, value: float) -> int:
        """Nearest raw value, half away from zero, saturated to the representable range."""
        if not math.isfinite(value):
            raise ValueError(f"{self.name}: non-finite value {value!r}")
        scaled = value / self.lsb
        raw = int(math.floor(abs(scaled) + 0.5))
        raw = raw if scaled >= 0 else -raw
        return max(self.raw_min, min(self.raw_max, raw))

    def is_valid(self, raw: int) -> bool:
        """True when ``raw`` lies in the signal's valid (range-checked) interval."""
        return self.valid_min <= raw <= self.valid_max


CLAMP_FORCE = RawScaling("clamp_force", "N", 1.0, 0, 65_535, 0, 50_000)
VOLTAGE = RawScaling("motor_voltage", "V", 0.01, -32_768, 32_767, -2_400, 2_400)

#: clamp-force error raw = request raw - measured raw; LSB equals CLAMP_FORCE.lsb.
FORCE_ERROR_LSB_N = CLAMP_FORCE.lsb

#: the paper's supply limit, +-20 V (0.01 V raw): every controller saturates its command
#: here (the fuzzy table reaches it as the centroid of its PB set), inside the valid +-24 V.
SUPPLY_LIMIT_RAW = 2000
