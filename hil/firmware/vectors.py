"""The binary files of the QEMU harness (firmware_model/c/target/vector_format.h).

Input: per task cycle the CAN frames fed to ``ecu_step``; output: per cycle the frames it
sent, plus the stack peak the harness measured and its number of calls. All integers
little-endian; a frame is ``u32 id, u8 dlc, 8 data bytes`` (bytes past the DLC are 0 in
the input; the output keeps the 8 bytes the firmware left in its tx frame, and
:func:`read_outputs` gives the first ``dlc`` of them, as the bus would carry).
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from firmware_model.frames import MAX_CLASSIC_DLC, MAX_STANDARD_ID, CanFrame

VECTORS_IN = "vectors.in"  # TARGET_VECTORS_IN: the names the harness opens, in its cwd
VECTORS_OUT = "vectors.out"
VERSION = 1
MAX_RX_FRAMES = 64  # TARGET_MAX_RX_FRAMES: frames the harness accepts per cycle
_HEADER = struct.Struct("<4sII")  # magic, version or value, count
_FRAME = struct.Struct("<IB8s")


class VectorFormatError(ValueError):
    """An output file that is not what the harness writes (truncated, wrong magic)."""


@dataclass(frozen=True)
class TargetOutputs:
    """What the harness wrote: the frames per cycle and its stack measurement."""

    tx: list[list[CanFrame]]
    stack_peak_bytes: int  # lowest stack address written, below the SP at the call
    step_calls: int


def _frame_bytes(frame: CanFrame) -> bytes:
    return _FRAME.pack(frame.arbitration_id, len(frame.data), frame.data.ljust(MAX_CLASSIC_DLC, b"\0"))


def encode_vectors(cycles: Sequence[Sequence[CanFrame]]) -> bytes:
    """The input file's bytes: per cycle the rx frames (at most MAX_RX_FRAMES)."""
    parts = [_HEADER.pack(b"EMBV", VERSION, len(cycles))]
    for k, frames in enumerate(cycles):
        if len(frames) > MAX_RX_FRAMES:
            raise ValueError(f"cycle {k}: {len(frames)} rx frames, the harness takes "
                             f"at most {MAX_RX_FRAMES}")
        parts.append(bytes([len(frames)]))
        parts.extend(_frame_bytes(f) for f in frames)
    return b"".join(parts)


def write_vectors(path: Path, cycles: Sequence[Sequence[CanFrame]]) -> None:
    path.write_bytes(encode_vectors(cycles))


def decode_outputs(data: bytes) -> TargetOutputs:
    """The harness's output bytes; VectorFormatError when they are not complete."""
    def take(n: int) -> bytes:
        nonlocal pos
        if pos + n > len(data):
            raise VectorFormatError(f"output ends at byte {len(data)}, {pos + n} expected")
        chunk = data[pos:pos + n]
        pos += n
        return chunk

    pos = 0
    magic, version, n_cycles = _HEADER.unpack(take(_HEADER.size))
    if magic != b"EMBO" or version != VERSION:
        raise VectorFormatError(f"output header {magic!r} version {version}, "
                                f"b'EMBO' version {VERSION} expected")
    tx: list[list[CanFrame]] = []
    for _k in range(n_cycles):
        frames = []
        for _i in range(take(1)[0]):
            can_id, dlc, payload = _FRAME.unpack(take(_FRAME.size))
            if can_id > MAX_STANDARD_ID or dlc > MAX_CLASSIC_DLC:
                raise VectorFormatError(f"cycle {_k}: frame id {can_id:#x} dlc {dlc}: "
                                        "not a classic 11-bit CAN frame")
            frames.append(CanFrame(can_id, payload[:dlc]))
        tx.append(frames)
    magic, stack_peak, calls = _HEADER.unpack(take(_HEADER.size))
    if magic != b"STCK":
        raise VectorFormatError(f"output trailer {magic!r}, b'STCK' expected")
    if pos != len(data):
        raise VectorFormatError(f"{len(data) - pos} bytes after the trailer")
    return TargetOutputs(tx=tx, stack_peak_bytes=stack_peak, step_calls=calls)


def read_outputs(path: Path) -> TargetOutputs:
    return decode_outputs(path.read_bytes())
