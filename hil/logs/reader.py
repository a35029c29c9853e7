"""Reading a recorded CAN log, in any format python-can reads, strictly.

The formats are a registry keyed by file suffix (:data:`LOG_FORMATS`, in
:mod:`hil.logs.formats` with the code that drives each reader); each entry names
python-can's own reader class; the log read back is a :class:`CanLog`
(:mod:`hil.logs.canlog`). python-can's readers are lenient: a cut-off ASC line gives a
frame with fewer data bytes than its DLC, a truncated BLF container is decompressed as
far as it goes, and some parse errors surface as bare ``ValueError``/``struct.error``
tracebacks. :func:`read_log` owns the strictness on top of them:

* every frame is checked (data length agrees with the DLC, identifier in range,
  finite, non-decreasing timestamps);
* a text log whose last line has no end of line is *truncated* (python-can's writers
  end every line; a writer killed mid-write leaves a partial last line);
* a BLF file that ends inside an object, or is shorter than its header says, is
  truncated; one whose header was never finalised (writer killed) is read up to its
  last complete container and reported in :attr:`CanLog.notes`;
* an empty file, or a log without a single CAN frame, is an error.

Each problem raises :class:`firmware_model.errors.InputError` with one line
``<file>: <position>: <what is wrong>``; the position is ``line N`` for text formats
and ``byte N`` for binary ones.

Timestamps: ASC readers give times relative to the measurement start by default,
the others absolute ones; :attr:`LoggedFrame.time_s` is always seconds since the
log's *first frame*, whatever the format stored.
"""

from __future__ import annotations

import math
from pathlib import Path

import can

from firmware_model.errors import InputError
from hil.logs.canlog import CanLog, LoggedFrame
from hil.logs.formats import (
    LOG_FORMATS,
    NEWLINE,
    LogFormat,
    iter_binary,
    iter_by_path,
    iter_text,
    log_format_for,
)

__all__ = [
    "LOG_FORMATS",
    "CanLog",
    "LogFormat",
    "LoggedFrame",
    "read_log",
    "log_format_for",
]


def _check_frame(msg: can.Message) -> str | None:
    """What is wrong with a frame python-can produced, or None."""
    if msg.timestamp is None or not math.isfinite(float(msg.timestamp)):
        return f"timestamp {msg.timestamp!r} is not a finite number"
    if msg.is_error_frame:
        return None
    max_id = 0x1FFFFFFF if msg.is_extended_id else 0x7FF
    if not 0 <= msg.arbitration_id <= max_id:
        kind = "extended" if msg.is_extended_id else "standard"
        return f"identifier 0x{msg.arbitration_id:X} out of range for a {kind} frame"
    if msg.is_remote_frame:
        return None
    n_data = len(msg.data or b"")
    if msg.is_fd:
        if n_data != msg.dlc and can.util.len2dlc(n_data) != can.util.len2dlc(msg.dlc):
            return f"FD frame 0x{msg.arbitration_id:X}: {n_data} data bytes for length {msg.dlc}"
        return None
    if not 0 <= msg.dlc <= 15:
        return f"frame 0x{msg.arbitration_id:X}: DLC {msg.dlc} out of range 0..15"
    if n_data != min(msg.dlc, 8):
        return (
            f"frame 0x{msg.arbitration_id:X}: {n_data} data bytes for DLC {msg.dlc} "
            "(cut off or corrupt)"
        )
    return None


def read_log(path: str | Path) -> CanLog:
    """Read every frame of ``path`` (format by suffix), strictly; see the module doc.

    Raises :class:`InputError` (one line, file and position) for an unknown suffix,
    an empty, truncated or corrupt file, or a log without a CAN frame. A missing or
    unreadable file raises the usual ``OSError`` (the CLI prints it as one line).
    """
    path = Path(path)
    fmt = log_format_for(path)
    raw = path.read_bytes()
    if not raw:
        raise InputError(f"{path}: byte 0: empty log (0 bytes)")
    notes: list[str] = []
    if fmt.by_path:
        pairs = iter_by_path(path, fmt)
    elif fmt.text:
        pairs = iter_text(path, fmt, raw, notes)
    else:
        pairs = iter_binary(path, fmt, raw, notes)
    frames: list[LoggedFrame] = []
    first_ts: float | None = None
    last_ts = -math.inf
    for msg, position in pairs:
        problem = _check_frame(msg)
        if problem is not None:
            raise InputError(f"{path}: {position}: corrupt {fmt.name} log: {problem}")
        ts = float(msg.timestamp)
        if ts < last_ts:
            raise InputError(
                f"{path}: {position}: corrupt {fmt.name} log: timestamp {ts:.6f} s goes "
                f"back from {last_ts:.6f} s"
            )
        last_ts = ts
        if first_ts is None:
            first_ts = ts
        frames.append(
            LoggedFrame(
                index=len(frames),
                time_s=ts - first_ts,
                timestamp_s=ts,
                arbitration_id=int(msg.arbitration_id),
                data=bytes(msg.data or b""),
                is_extended_id=bool(msg.is_extended_id),
                is_remote_frame=bool(msg.is_remote_frame),
                is_error_frame=bool(msg.is_error_frame),
                is_fd=bool(msg.is_fd),
                is_rx=bool(msg.is_rx),
                channel=msg.channel,
                position=position,
                dlc=int(msg.dlc),
            )
        )
    if not frames:
        where = (f"line {raw.count(NEWLINE)}" if fmt.text
                 else "row 0" if fmt.by_path else f"byte {len(raw)}")
        raise InputError(f"{path}: {where}: empty log: no CAN frame in the file")
    return CanLog(path=path, format=fmt.name, frames=tuple(frames), notes=tuple(notes))
