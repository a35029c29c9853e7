"""E2E detection of corrupted frames, measured on real protected frames of the DBC."""

from __future__ import annotations

from math import comb

import cantools
import pytest

from firmware_model.com_contract import CONTRACT_FRAMES, DEFAULT_DBC_PATH, load_contract
from firmware_model.e2e import USABLE_STATUSES, E2EP02Config, P02Checker
from hil.reliability.e2e_coverage import (
    contract_bit_errors,
    e2e_config,
    predicted_random_accept_rate,
    protected_frames,
    random_corruption,
    realistic_frames,
)


def test_realistic_frames_decode_to_plausible_values_with_cantools() -> None:
    contract = load_contract()
    db = cantools.database.load_file(DEFAULT_DBC_PATH, strict=True)
    force = db.decode_message("CORNER_ClampForce", realistic_frames(contract, "CORNER_ClampForce")[0])
    assert force["ClampForce_Measured"] == 11_950
    volt = db.decode_message("ECU_VoltageCmd", realistic_frames(contract, "ECU_VoltageCmd")[0])
    assert volt["VoltageCmd_MotorVoltage"] == pytest.approx(5.5)
    frames = realistic_frames(contract, "CORNER_MotorState")
    assert sorted({f[1] & 0x0F for f in frames[1:]}) == list(range(16))  # all counters


@pytest.mark.parametrize("weight", [1, 2])
def test_every_single_and_double_bit_corruption_of_every_frame_is_detected(weight: int) -> None:
    results = contract_bit_errors(weight)
    assert [r.frame for r in results] == list(CONTRACT_FRAMES)
    for r in results:
        n_bits = 8 * r.length_bytes
        assert r.trials == 16 * comb(n_bits, weight)  # every pattern at every counter
        assert r.missed == 0, (r.frame, r.missed_examples)


def test_the_exhaustive_check_would_see_a_missed_corruption() -> None:
    """Guard: with Data IDs 0x00/0x0E for counters 0/1, flipping the counter's LSB
    (bit 8) is compensated by the other Data ID, and the count must show it."""
    from hil.reliability.e2e_coverage import exhaustive_bit_errors

    weak = E2EP02Config((0x00, 0x0E) + (0x00,) * 14, 4)
    frames = protected_frames(weak, [bytes([0, 0, 0x2E, 0x2E])] * 17)
    result = exhaustive_bit_errors("weak", weak, frames, 1)
    assert result.missed >= 1 and (0, (8,)) in result.missed_examples


def test_prediction_equals_the_exact_count_over_all_error_patterns_of_a_short_frame() -> None:
    """n = 16 bits: every non-zero error pattern, steady-state receiver, per counter."""
    config = E2EP02Config((0x5A,) * 16, 2)
    frames = protected_frames(config, [bytes(2)] * 5)
    receiver = P02Checker(config)
    for frame in frames[:-1]:
        receiver.check(frame)
    target = frames[-1]
    accepted = 0
    for e in range(1, 1 << 16):
        trial = P02Checker.__new__(P02Checker)
        trial.__dict__.update(receiver.__dict__)
        corrupted = bytes([target[0] ^ (e & 0xFF), target[1] ^ (e >> 8)])
        accepted += trial.check(corrupted) in USABLE_STATUSES
    assert accepted / 65_535 == pytest.approx(predicted_random_accept_rate(config), rel=1e-12)
    assert accepted == 2 * 2 ** (16 - 12) - 1


@pytest.mark.parametrize("frame", ["CORNER_ClampForce", "CORNER_MotorState"])
def test_random_corruption_accept_rate_matches_crc8_times_counter_prediction(frame: str) -> None:
    contract = load_contract()
    config = e2e_config(contract, frame)
    result = random_corruption(frame, config, realistic_frames(contract, frame), 200_000, seed=2026)
    assert result.predicted_rate == pytest.approx(1 / 2048, rel=1e-3)
    assert abs(result.z) < 4.5, result  # binomial, 4.5 sigma
    crc_rate = result.accepted_crc_only / result.trials  # CRC alone: ~1/256
    assert abs(crc_rate - 1 / 256) < 4.5 * (crc_rate * (1 - crc_rate) / result.trials) ** 0.5


def test_three_bit_random_errors_are_all_detected_by_crc8h2f() -> None:
    contract = load_contract()
    config = e2e_config(contract, "ECU_Status")
    result = random_corruption("ECU_Status", config, realistic_frames(contract, "ECU_Status"), 20_000, 1, bits=3)
    assert result.accepted == 0 and result.accepted_crc_only == 0
