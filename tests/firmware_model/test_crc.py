"""CRC-8 SAE J1850 and CRC-8H2F against the AUTOSAR check values (e2e-crc.md)."""

from __future__ import annotations

import crccheck  # cantools' CRC dependency: an independent implementation
import pytest
from hypothesis import given
from hypothesis import strategies as st

from firmware_model.crc import crc8_h2f, crc8_h2f_linear, crc8_sae_j1850, make_table, residue

VECTORS = [  # input, J1850, H2F
    ("00 00 00 00", 0x59, 0x12),
    ("F2 01 83", 0x37, 0xC2),
    ("0F AA 00 55", 0x79, 0xC6),
    ("00 FF 55 11", 0xB8, 0x77),
    ("33 22 55 AA BB CC DD EE FF", 0xCB, 0x11),
    ("92 6B 55", 0x8C, 0x33),
    ("FF FF FF FF", 0x74, 0x6C),
]


@pytest.mark.parametrize(("hex_in", "j1850", "h2f"), VECTORS)
def test_autosar_test_vectors(hex_in: str, j1850: int, h2f: int) -> None:
    data = bytes.fromhex(hex_in)
    assert crc8_sae_j1850(data) == j1850
    assert crc8_h2f(data) == h2f


def test_check_values_of_123456789() -> None:
    assert crc8_sae_j1850(b"123456789") == 0x4B
    assert crc8_h2f(b"123456789") == 0xDF


def test_residues() -> None:
    assert residue(crc8_sae_j1850) == 0xC4
    assert residue(crc8_h2f) == 0x42


def test_table_rejects_non_8_bit_polynomial() -> None:
    with pytest.raises(ValueError):
        make_table(0x12F)


@given(st.binary(max_size=12), st.binary(max_size=12))
def test_chained_call_equals_one_call(a: bytes, b: bytes) -> None:
    for fn in (crc8_h2f, crc8_sae_j1850):
        assert fn(b, fn(a), first_call=False) == fn(a + b)


@given(st.binary(max_size=16))
def test_matches_crccheck(data: bytes) -> None:
    assert crc8_h2f(data) == crccheck.crc.Crc8Autosar().calc(data)
    assert crc8_sae_j1850(data) == crccheck.crc.Crc8SaeJ1850().calc(data)


@given(st.binary(min_size=1, max_size=9).flatmap(lambda a: st.tuples(st.just(a), st.binary(min_size=len(a), max_size=len(a)))))
def test_linear_part_gives_the_syndrome(pair: tuple[bytes, bytes]) -> None:
    a, b = pair
    diff = bytes(x ^ y for x, y in zip(a, b))
    assert crc8_h2f(a) ^ crc8_h2f(b) == crc8_h2f_linear(diff)
