"""Integer helpers: saturation, rounding half away from zero, widths."""

from __future__ import annotations

from fractions import Fraction

import pytest

from firmware_model.fixedpoint import IntFormat, bits_needed, round_div, round_shift, saturate


def _reference_round(q: Fraction) -> int:
    magnitude = int(abs(q) + Fraction(1, 2))  # floor(|q| + 1/2)
    return magnitude if q >= 0 else -magnitude


@pytest.mark.parametrize("shift", [0, 1, 3, 8, 11])
def test_round_shift_is_half_away_from_zero_and_odd(shift):
    for value in range(-3000, 3001, 7):
        expected = _reference_round(Fraction(value, 1 << shift))
        assert round_shift(value, shift) == expected
        assert round_shift(-value, shift) == -expected


def test_round_shift_ties():
    assert round_shift(3, 1) == 2 and round_shift(-3, 1) == -2 and round_shift(1, 1) == 1
    assert round_shift(5, 0) == 5


def test_round_div_matches_exact_rounding():
    for n in range(-50, 51):
        for d in (1, 2, 3, 7, -4):
            assert round_div(n, d) == _reference_round(Fraction(n, d))


def test_saturate_and_format_limits():
    assert saturate(5, -2, 3) == 3 and saturate(-9, -2, 3) == -2 and saturate(1, -2, 3) == 1
    q = IntFormat("v", 16, True, 0, 0.01, "V")
    assert (q.min_raw, q.max_raw, q.q_format, q.c_type) == (-32768, 32767, "Q15.0", "int16_t")
    assert q.saturate(40_000) == 32767 and not q.fits(32768) and q.fits(-32768)
    u = IntFormat("f", 3, False, 3, 1.0, "-")
    assert (u.min_raw, u.max_raw, u.q_format, u.lsb) == (0, 7, "UQ0.3", 0.125)


def test_headroom_bits():
    q = IntFormat("v", 16, True, 0, 0.01, "V")
    assert q.headroom_bits(2400) == 3  # 2400 << 3 = 19200 fits, << 4 = 38400 does not
    assert q.headroom_bits(32767) == 0
    assert q.headroom_bits(0) == 15


def test_bits_needed():
    assert bits_needed(-128, 127) == 8 and bits_needed(0, 128) == 9 and bits_needed(-2400, 2400) == 13
