"""Integer helpers for the ECU's fixed-point path: widths, saturation, rounding.

Everything here works on plain Python ints and never produces a float. The ECU code
holds every quantity to a declared width (:class:`IntFormat`) and calls these helpers
where a C implementation would saturate or round.

Conventions (stated once, here):

* **Q format** ``Qm.n`` (signed) / ``UQm.n`` (unsigned): a ``bits``-wide two's-complement
  (or unsigned) integer with ``n`` fractional bits, i.e. physical = raw * lsb where the
  lsb is the base unit of the quantity divided by ``2**n``. ``m`` counts the integer
  bits without the sign bit, so ``m + n + 1 == bits`` for signed and ``m + n == bits``
  for unsigned formats.
* **Overflow:** saturate to the representable range, never wrap
  (:func:`saturate`, :meth:`IntFormat.saturate`).
* **Rounding:** round half away from zero (:func:`round_shift`, :func:`round_div`),
  the same rule as :meth:`firmware_model.scaling.RawScaling.physical_to_raw`, so the
  integer path is odd-symmetric: ``f(-x) == -f(x)`` whenever the data are.
"""

from __future__ import annotations

from dataclasses import dataclass

#: The range of a C ``int32_t``.
INT32_MIN, INT32_MAX = -(1 << 31), (1 << 31) - 1


def saturate(value: int, lo: int, hi: int) -> int:
    """``value`` clamped to ``[lo, hi]`` (integers in, integer out)."""
    if value < lo:
        return lo
    if value > hi:
        return hi
    return value


def round_shift(value: int, shift: int) -> int:
    """``value / 2**shift`` rounded half away from zero (``shift >= 0``).

    Exact for any int: the sign is split off so the result is odd-symmetric,
    ``round_shift(-x, s) == -round_shift(x, s)``.
    """
    if shift <= 0:
        return value << -shift
    half = 1 << (shift - 1)
    if value >= 0:
        return (value + half) >> shift
    return -((-value + half) >> shift)


def round_div(numerator: int, denominator: int) -> int:
    """``numerator / denominator`` rounded half away from zero (``denominator != 0``)."""
    if denominator < 0:
        numerator, denominator = -numerator, -denominator
    if numerator >= 0:
        return (2 * numerator + denominator) // (2 * denominator)
    return -((-2 * numerator + denominator) // (2 * denominator))


def bits_needed(lo: int, hi: int) -> int:
    """Smallest two's-complement width holding every value in ``[lo, hi]``."""
    bits = 1
    while not (-(1 << (bits - 1)) <= lo and hi <= (1 << (bits - 1)) - 1):
        bits += 1
    return bits


@dataclass(frozen=True)
class IntFormat:
    """A declared integer width: ``bits`` wide, signed or not, ``frac_bits`` fractional.

    ``unit_lsb`` is the physical value of one integer step of the *base* quantity
    (for example 0.01 V for the voltage signal); the LSB of this format is
    ``unit_lsb / 2**frac_bits`` (see :attr:`lsb`).
    """

    name: str
    bits: int
    signed: bool
    frac_bits: int
    unit_lsb: float
    unit: str

    @property
    def min_raw(self) -> int:
        """Smallest representable integer."""
        return -(1 << (self.bits - 1)) if self.signed else 0

    @property
    def max_raw(self) -> int:
        """Largest representable integer."""
        return (1 << (self.bits - 1)) - 1 if self.signed else (1 << self.bits) - 1

    @property
    def lsb(self) -> float:
        """Physical value of one integer step (edge use only: reports, plots)."""
        return self.unit_lsb / (1 << self.frac_bits)

    @property
    def q_format(self) -> str:
        """``Qm.n`` / ``UQm.n`` text (see the module docstring)."""
        int_bits = self.bits - self.frac_bits - (1 if self.signed else 0)
        return f"{'' if self.signed else 'U'}Q{int_bits}.{self.frac_bits}"

    @property
    def c_type(self) -> str:
        """The C storage type of this width (``int16_t`` ...)."""
        width = next(w for w in (8, 16, 32, 64) if w >= self.bits)
        return f"{'' if self.signed else 'u'}int{width}_t"

    def fits(self, value: int) -> bool:
        """True when ``value`` is representable without saturation."""
        return self.min_raw <= value <= self.max_raw

    def saturate(self, value: int) -> int:
        """``value`` saturated to the representable range."""
        return saturate(value, self.min_raw, self.max_raw)

    def headroom_bits(self, observed_abs_max: int) -> int:
        """Unused magnitude bits above ``observed_abs_max`` (never negative).

        The number of left shifts the largest observed magnitude could take and still
        be representable: ``floor(log2(max_raw / observed_abs_max))``; all magnitude
        bits when nothing non-zero was observed.
        """
        limit = self.max_raw
        magnitude_bits = self.bits - (1 if self.signed else 0)
        if observed_abs_max <= 0:
            return magnitude_bits
        bits = 0
        while (observed_abs_max << (bits + 1)) <= limit:
            bits += 1
        return bits

    def describe(self) -> dict[str, object]:
        """The declaration as a JSON-ready dict (for reports and artifacts)."""
        return {
            "name": self.name,
            "q_format": self.q_format,
            "c_type": self.c_type,
            "bits": self.bits,
            "signed": self.signed,
            "lsb": self.lsb,
            "unit": self.unit,
            "min_raw": self.min_raw,
            "max_raw": self.max_raw,
            "min_physical": self.min_raw * self.lsb,
            "max_physical": self.max_raw * self.lsb,
            "rounding": "half away from zero",
            "overflow": "saturate",
        }
