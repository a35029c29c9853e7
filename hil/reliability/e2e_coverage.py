"""What the E2E protection catches: exhaustive bit errors and random corruption.

Frames are real protected frames (``P02Protector`` over realistic payloads); the
receiver is the real ``P02Checker`` of :mod:`firmware_model.e2e`, in the state it has
in a running system (it accepted the frames before the corrupted one). A corruption
counts as *detected* when the check returns a status whose data the receiver may not
use (anything outside ``USABLE_STATUSES``: WRONGCRC, REPEATED, WRONGSEQUENCE, SYNC).

Bit position b is bit ``b % 8`` of byte ``b // 8`` (byte 0 is the CRC).

Prediction for random corruption (derived in docs/reliability.md)
-------------------------------------------------------------------
Error pattern e uniform over the 2^n - 1 non-zero patterns of an n-bit frame. Every
frame of this bus uses one Data ID for all counter values, so the profile-2 CRC is
affine in the frame: the check passes iff ``e`` lies in the CRC code, a linear subspace
of dimension n - 8 (byte 0 is fixed by bytes 1..N-1). Bytes 1..N-1 of a codeword are
free, so the 4-bit counter error ``e_c`` is uniform over the code: 2^(n-12) codewords
per value (one fewer for e_c = 0, which excludes e = 0). In steady state the receiver
accepts counter deltas 1 .. MaxDeltaCounterInit + 1, i.e. A = MaxDeltaCounterInit + 1
of the 16 counter values (e_c = 0 and one more). Hence::

    P(accept) = (A * 2^(n-12) - 1) / (2^n - 1)  ~=  (1/256) * (A/16)

= 1/2048 for A = 2: the CRC alone lets 1/256 through, the counter a further A/16.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from firmware_model import com
from firmware_model.com_contract import CONTRACT_FRAMES, Contract, load_contract
from firmware_model.e2e import USABLE_STATUSES, E2EP02Config, E2EStatus, P02Checker, P02Protector

#: Realistic raw signal values of a brake application at about 12 kN (cycle k adds the
#: drift given as the second element, so consecutive frames differ like real ones).
REALISTIC_RAW: dict[str, dict[str, tuple[int, int]]] = {
    "ECU_VoltageCmd": {"VoltageCmd_DriveEnable": (1, 0), "VoltageCmd_MotorVoltage": (550, -7)},
    "CORNER_ClampForce": {"ClampForce_Measured": (11_950, 3)},
    "CORNER_MotorState": {
        "MotorState_DriverStatus": (1, 0),  # ACTIVE
        "MotorState_Speed": (123, -2),  # 12.3 rad/s
        "MotorState_Current": (850, 5),  # 8.50 A
        "MotorState_SpindlePos": (4_210, 1),  # 0.421 mm
    },
    "VCU_BrakeRequest": {"BrakeRequest_ClampForce": (12_000, 0)},
    "ECU_Status": {
        "Status_EcuState": (2, 0),  # ACTIVE
        "Status_ClampForce": (11_950, 3),
        "Status_ForceRequest": (12_000, 0),
    },
}


def e2e_config(contract: Contract, frame: str) -> E2EP02Config:
    return com.e2e_config(contract.frame(frame))


def realistic_frames(contract: Contract, frame: str, count: int = 17) -> list[bytes]:
    """``count`` consecutive protected frames of ``frame`` (counters 1, 2, ..)."""
    layout = contract.frame(frame)
    payloads = []
    for k in range(count):
        raw = {name: base + k * drift for name, (base, drift) in REALISTIC_RAW[frame].items()}
        payloads.append(bytes(layout.pack(raw)))
    return protected_frames(e2e_config(contract, frame), payloads)


def contract_bit_errors(weight: int, dbc_path: str | None = None) -> list["BitErrorResult"]:
    """:func:`exhaustive_bit_errors` of every frame of the contract, all 16 counters."""
    contract = load_contract(dbc_path)
    return [
        exhaustive_bit_errors(name, e2e_config(contract, name), realistic_frames(contract, name), weight)
        for name in CONTRACT_FRAMES
    ]


def protected_frames(config: E2EP02Config, payloads: Sequence[bytes]) -> list[bytes]:
    """The frames a profile-2 sender puts on the bus for ``payloads`` (counter, CRC)."""
    sender = P02Protector(config)
    out = []
    for payload in payloads:
        data = bytearray(payload)
        sender.protect(data)
        out.append(bytes(data))
    return out


def _clone(checker: P02Checker) -> P02Checker:
    twin = P02Checker.__new__(P02Checker)
    twin.__dict__.update(checker.__dict__)
    return twin


def _flip(data: bytes, bits: Sequence[int]) -> bytes:
    out = bytearray(data)
    for b in bits:
        out[b // 8] ^= 1 << (b % 8)
    return bytes(out)


@dataclass(frozen=True)
class BitErrorResult:
    """Outcome of flipping every ``weight``-bit pattern of every frame of a sequence."""

    frame: str
    length_bytes: int
    weight: int
    patterns_per_frame: int
    trials: int
    missed: int
    statuses: dict[str, int] = field(default_factory=dict)
    missed_examples: tuple[tuple[int, tuple[int, ...]], ...] = ()


def exhaustive_bit_errors(
    name: str, config: E2EP02Config, frames: Sequence[bytes], weight: int
) -> BitErrorResult:
    """Flip every ``weight``-bit pattern in each of ``frames[1:]``, check each once.

    The receiver first accepts ``frames[0]``; before trial frame j it has accepted
    frames 0..j-1 (the uncorrupted ones), so each pattern meets a steady-state
    receiver. Pass 17 frames to cover all 16 counter values.
    """
    n_bits = 8 * config.length_bytes
    patterns = list(itertools.combinations(range(n_bits), weight))
    receiver = P02Checker(config)
    receiver.check(frames[0])
    statuses: dict[str, int] = {}
    missed: list[tuple[int, tuple[int, ...]]] = []
    trials = 0
    for frame in frames[1:]:
        for bits in patterns:
            status = _clone(receiver).check(_flip(frame, bits))
            statuses[status.name] = statuses.get(status.name, 0) + 1
            trials += 1
            if status in USABLE_STATUSES:
                missed.append((frame[1] & 0x0F, bits))
        status = receiver.check(frame)
        if status not in USABLE_STATUSES:
            raise AssertionError(f"{name}: uncorrupted frame rejected ({status.name})")
    return BitErrorResult(
        name, config.length_bytes, weight, len(patterns), trials, len(missed),
        dict(sorted(statuses.items())), tuple(missed[:10]),
    )


def predicted_random_accept_rate(config: E2EP02Config) -> float:
    """P(a uniformly random non-zero error pattern is accepted), see the module doc.

    Valid for a Data ID list with one value (the CRC is then affine in the frame).
    """
    if len(set(config.data_id_list)) != 1:
        raise ValueError("prediction derived for a single Data ID per frame")
    n = 8 * config.length_bytes
    accepted_counters = min(16, config.max_delta_counter_init + 1)
    return (accepted_counters * 2 ** (n - 12) - 1) / (2**n - 1)


@dataclass(frozen=True)
class RandomCorruptionResult:
    """Accepted count of random corruptions against the prediction."""

    frame: str
    length_bytes: int
    model: str
    trials: int
    accepted: int
    accepted_crc_only: int
    predicted_rate: float
    statuses: dict[str, int] = field(default_factory=dict)

    @property
    def rate(self) -> float:
        return self.accepted / self.trials

    @property
    def sigma(self) -> float:
        """Binomial standard deviation of ``accepted`` under the prediction."""
        p = self.predicted_rate
        return float((self.trials * p * (1 - p)) ** 0.5)

    @property
    def z(self) -> float:
        """(accepted - expected) / sigma."""
        return (self.accepted - self.trials * self.predicted_rate) / self.sigma if self.sigma else 0.0


def random_corruption(
    name: str,
    config: E2EP02Config,
    frames: Sequence[bytes],
    trials: int,
    seed: int,
    *,
    bits: int | None = None,
    progress: Callable[[int], None] | None = None,
) -> RandomCorruptionResult:
    """Corrupt ``trials`` frames at random and count what the receiver accepts.

    ``bits`` None: error pattern uniform over all non-zero patterns (the model of the
    prediction); ``bits`` = k: k distinct random bit positions (k-bit errors). The
    frame corrupted in trial t is ``frames[1 + t % (len(frames) - 1)]`` with the
    receiver in steady state (as in :func:`exhaustive_bit_errors`).
    """
    rng = np.random.default_rng(seed)
    n_bytes = config.length_bytes
    n_bits = 8 * n_bytes
    receivers = []
    receiver = P02Checker(config)
    receiver.check(frames[0])
    for frame in frames[1:]:
        receivers.append((_clone(receiver), frame))
        receiver.check(frame)
    statuses: dict[str, int] = {}
    accepted = crc_ok = 0
    chunk = 50_000
    done = 0
    while done < trials:
        m = min(chunk, trials - done)
        if bits is None:
            errors = rng.integers(0, 256, size=(m, n_bytes), dtype=np.uint8)
            zero = ~errors.any(axis=1)
            while zero.any():  # exclude the zero pattern (no corruption)
                errors[zero] = rng.integers(0, 256, size=(int(zero.sum()), n_bytes), dtype=np.uint8)
                zero = ~errors.any(axis=1)
        else:
            errors = np.zeros((m, n_bits), dtype=np.uint8)
            for row in range(m):
                errors[row, rng.choice(n_bits, size=bits, replace=False)] = 1
            errors = np.packbits(errors, axis=1, bitorder="little")
        for row in range(m):
            state, frame = receivers[(done + row) % len(receivers)]
            corrupted = bytes(a ^ b for a, b in zip(frame, errors[row].tobytes()))
            status = _clone(state).check(corrupted)
            statuses[status.name] = statuses.get(status.name, 0) + 1
            if status != E2EStatus.WRONGCRC:
                crc_ok += 1
            if status in USABLE_STATUSES:
                accepted += 1
        done += m
        if progress is not None:
            progress(done)
    predicted = predicted_random_accept_rate(config) if bits is None else float("nan")
    model = "uniform non-zero error pattern" if bits is None else f"{bits} random bits"
    return RandomCorruptionResult(
        name, n_bytes, model, trials, accepted, crc_ok, predicted, dict(sorted(statuses.items()))
    )
