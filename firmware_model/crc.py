"""CRC-8 routines of the AUTOSAR CRC library, table driven, integers only.

Two 8-bit CRCs, both MSB first (no reflection), init 0xFF, final XOR 0xFF:

=================  ======  ==================  =====  =======
name               poly    AUTOSAR function    check  residue
=================  ======  ==================  =====  =======
CRC-8 SAE J1850    0x1D    Crc_CalculateCRC8   0x4B   0xC4
CRC-8H2F           0x2F    Crc_CalculateCRC8H2F 0xDF  0x42
=================  ======  ==================  =====  =======

("check" is the CRC of the ASCII bytes ``123456789``.)

The functions follow the AUTOSAR calling convention so that the E2E profiles can be
written as the standard writes them: ``crc(data, start_value, first_call)``. With
``first_call=True`` the start value is ignored and the register starts at 0xFF; with
``first_call=False`` the register starts at ``start_value ^ 0xFF`` (the previous
call's result with its final XOR undone), so chaining two calls equals one call over
the concatenated bytes.

CRC-8H2F (Hamming distance 4 up to 119 data bits) is the CRC of E2E profile 2, the
profile of this bus; SAE J1850 is kept for comparison (profile 1) and because
the reference check values of both are pinned by tests.
"""

from __future__ import annotations

from collections.abc import Iterable

CRC8_SAE_J1850_POLY = 0x1D
CRC8H2F_POLY = 0x2F
_INIT = 0xFF
_XOR_OUT = 0xFF


def make_table(poly: int) -> tuple[int, ...]:
    """The 256-entry MSB-first lookup table of an 8-bit polynomial (x^8 implicit)."""
    if not 0 < poly <= 0xFF:
        raise ValueError(f"8-bit polynomial expected, got {poly:#x}")
    table = []
    for byte in range(256):
        reg = byte
        for _ in range(8):
            reg = ((reg << 1) ^ poly) & 0xFF if reg & 0x80 else (reg << 1) & 0xFF
        table.append(reg)
    return tuple(table)


_TABLE_J1850 = make_table(CRC8_SAE_J1850_POLY)
_TABLE_H2F = make_table(CRC8H2F_POLY)


def crc_register(table: tuple[int, ...], data: Iterable[int], reg: int) -> int:
    """Run the raw CRC register ``reg`` over ``data`` (no init, no final XOR)."""
    for byte in data:
        reg = table[reg ^ byte]
    return reg


def crc8_sae_j1850(data: Iterable[int], start_value: int = 0xFF, first_call: bool = True) -> int:
    """AUTOSAR Crc_CalculateCRC8: CRC-8 SAE J1850 (poly 0x1D, init 0xFF, xorout 0xFF)."""
    reg = _INIT if first_call else (start_value ^ _XOR_OUT) & 0xFF
    return crc_register(_TABLE_J1850, data, reg) ^ _XOR_OUT


def crc8_h2f(data: Iterable[int], start_value: int = 0xFF, first_call: bool = True) -> int:
    """AUTOSAR Crc_CalculateCRC8H2F: CRC-8H2F (poly 0x2F, init 0xFF, xorout 0xFF)."""
    reg = _INIT if first_call else (start_value ^ _XOR_OUT) & 0xFF
    return crc_register(_TABLE_H2F, data, reg) ^ _XOR_OUT


def crc8_h2f_linear(data: Iterable[int]) -> int:
    """The linear part of CRC-8H2F (register 0, no final XOR).

    For two messages of equal length, ``crc(a) ^ crc(b) == crc8_h2f_linear(a ^ b)``:
    the syndrome of an error pattern, used to analyse which corruptions pass.
    """
    return crc_register(_TABLE_H2F, data, 0)


def residue(crc_function, width_bytes: int = 1) -> int:  # type: ignore[no-untyped-def]
    """The 'magic check' residue: the CRC of a codeword (message + its CRC), before
    the final XOR; independent of the message. For documentation and tests."""
    message = b"123456789"
    codeword = message + crc_function(message).to_bytes(width_bytes, "big")
    return crc_function(codeword) ^ _XOR_OUT
