"""Reading a recorded CAN log, in any format python-can reads, strictly.

The formats are a registry keyed by file suffix (:data:`LOG_FORMATS`); each entry
names python-can's own reader class. python-can's readers are lenient: a cut-off
ASC line gives a frame with fewer data bytes than its DLC, a truncated BLF container
is decompressed as far as it goes, and some parse errors surface as bare
``ValueError``/``struct.error`` tracebacks. :func:`read_log` owns the strictness on
top of them:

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

import logging
import math
import sqlite3
import struct
import zlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import can
from can.io.blf import FILE_HEADER_SIZE as BLF_HEADER_SIZE
from can.io.blf import BLFParseError

from firmware_model.errors import InputError

__all__ = [
    "LOG_FORMATS",
    "CanLog",
    "LogFormat",
    "LoggedFrame",
    "read_log",
    "log_format_for",
]


@dataclass(frozen=True)
class LoggedFrame:
    """One frame of a log.

    ``time_s``: seconds since the first frame of the log (>= 0).
    ``timestamp_s``: the timestamp as the reader gave it (format dependent).
    ``position``: where it is in the file (``line N`` / ``byte N``), for messages.
    """

    index: int
    time_s: float
    timestamp_s: float
    arbitration_id: int
    data: bytes
    is_extended_id: bool = False
    is_remote_frame: bool = False
    is_error_frame: bool = False
    is_fd: bool = False
    is_rx: bool = True
    channel: Any = None
    position: str = ""
    dlc: int | None = None  # as logged (for a remote frame the requested length)

    @property
    def is_data_frame(self) -> bool:
        """True for a classic or FD data frame (not remote, not error)."""
        return not (self.is_remote_frame or self.is_error_frame)


@dataclass(frozen=True)
class CanLog:
    """A log read by :func:`read_log`: its frames in file order, plus notes."""

    path: Path
    format: str
    frames: tuple[LoggedFrame, ...]
    notes: tuple[str, ...] = ()

    @property
    def duration_s(self) -> float:
        """Time from the first to the last frame, s."""
        return self.frames[-1].time_s if self.frames else 0.0

    def summary(self) -> dict[str, Any]:
        """JSON-ready description (path, format, frame count, duration, notes)."""
        return {
            "path": str(self.path),
            "format": self.format,
            "frames": len(self.frames),
            "duration_s": self.duration_s,
            "notes": list(self.notes),
        }


@dataclass(frozen=True)
class LogFormat:
    """One registry entry: a python-can reader class and whether the file is text."""

    name: str
    reader: Callable[..., can.io.generic.MessageReader]
    text: bool
    reader_kwargs: dict[str, Any] = field(default_factory=dict)
    by_path: bool = False  # the reader needs the file name (sqlite), not a file object


#: File suffix -> format. Adding a format is adding an entry.
LOG_FORMATS: dict[str, LogFormat] = {
    ".asc": LogFormat("asc", can.ASCReader, text=True),
    ".blf": LogFormat("blf", can.BLFReader, text=False),
    ".log": LogFormat("candump", can.CanutilsLogReader, text=True),
    ".trc": LogFormat("trc", can.TRCReader, text=True),
    ".csv": LogFormat("csv", can.CSVReader, text=True),
}
# Not registered: ".db" (python-can's SqliteWriter drops the frames still buffered when
# it is stopped, so no reliable file to test against; the by_path reading is ready:
# LogFormat("sqlite", can.SqliteReader, text=False, by_path=True)); ".mf4" (needs the
# asammdf extra, not installed).

NEWLINE = b"\n"

# Exceptions python-can's readers raise on malformed content.
_PARSE_ERRORS: tuple[type[BaseException], ...] = (
    ValueError,
    IndexError,
    KeyError,
    TypeError,
    OverflowError,
    struct.error,
    zlib.error,
    can.CanError,
    NotImplementedError,
    AttributeError,
    BLFParseError,  # a plain Exception subclass: a bad BLF signature or object header
)


def log_format_for(path: str | Path) -> LogFormat:
    """The registry entry for ``path``'s suffix; :class:`InputError` if unknown."""
    suffix = Path(path).suffix.lower()
    try:
        return LOG_FORMATS[suffix]
    except KeyError:
        known = ", ".join(sorted(LOG_FORMATS))
        raise InputError(
            f"{path}: unknown log format {suffix or '(no suffix)'!r}; known suffixes: {known}"
        ) from None


class _CountingLines:
    """Iterator over the lines of a decoded text, counting them (1-based)."""

    def __init__(self, lines: list[str]) -> None:
        self._lines = lines
        self.line_no = 0

    def __iter__(self) -> _CountingLines:
        return self

    def __next__(self) -> str:
        if self.line_no >= len(self._lines):
            raise StopIteration
        line = self._lines[self.line_no]
        self.line_no += 1
        return line

    def readline(self) -> str:
        try:
            return next(self)
        except StopIteration:
            return ""

    def close(self) -> None:
        """Nothing to release (the text is in memory)."""


class _CountingBinary:
    """Wrapper over a binary file recording offsets and short reads."""

    def __init__(self, raw: bytes) -> None:
        self._raw = raw
        self.offset = 0
        self.last_read_at = 0
        self.short_read_at: int | None = None

    def read(self, size: int = -1) -> bytes:
        self.last_read_at = self.offset
        if size is None or size < 0:
            chunk = self._raw[self.offset :]
        else:
            chunk = self._raw[self.offset : self.offset + size]
            if 0 < len(chunk) < size and self.short_read_at is None:
                self.short_read_at = self.offset
        self.offset += len(chunk)
        return chunk

    def seekable(self) -> bool:
        return False

    def close(self) -> None:
        """Nothing to release (the bytes are in memory)."""


def _one_line(err: BaseException) -> str:
    text = " ".join(str(err).split())
    name = type(err).__name__
    return f"{name}: {text}" if text else name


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


def _decode_text(path: Path, raw: bytes) -> list[str]:
    nul = raw.find(b"\x00")
    if nul >= 0:
        line = raw.count(b"\n", 0, nul) + 1
        raise InputError(f"{path}: line {line}: corrupt log: NUL byte in a text log")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        text = raw.decode("latin-1")  # vendor tools write comments in cp1252
    return text.splitlines(keepends=True)


class _ReaderWarnings(logging.Handler):
    """Collects the warnings python-can's readers log when they drop a bad line.

    python-can's TRC reader logs "Failed to parse message" and goes on; its ASC
    reader logs a DLC/length mismatch. Here such a warning is a corrupt log.
    """

    def __init__(self, source: _CountingLines) -> None:
        super().__init__(level=logging.WARNING)
        self._source = source
        self.messages: list[tuple[int, str]] = []

    def emit(self, record: logging.LogRecord) -> None:
        text = " ".join(record.getMessage().split())[:80]
        self.messages.append((self._source.line_no, text))

    def __enter__(self) -> _ReaderWarnings:
        self._logger = logging.getLogger("can.io")
        self._logger.addHandler(self)
        self._propagate = self._logger.propagate
        self._logger.propagate = False
        return self

    def __exit__(self, *exc: object) -> None:
        self._logger.removeHandler(self)
        self._logger.propagate = self._propagate


def _iter_text(
    path: Path, fmt: LogFormat, raw: bytes, notes: list[str]
) -> Iterator[tuple[can.Message, str]]:
    lines = _decode_text(path, raw)
    if fmt.name == "asc" and not any(l.strip().lower() == "end triggerblock" for l in lines[-3:]):
        notes.append("no 'End TriggerBlock' line (writer killed?): read up to the last "
                     "complete line")
    last = lines[-1] if lines else ""
    if last and not last.endswith(("\n", "\r")):
        raise InputError(
            f"{path}: line {len(lines)}: truncated log: the last line ends without an "
            f"end of line ({last.strip()[:40]!r})"
        )
    source = _CountingLines(lines)
    try:
        with _ReaderWarnings(source) as warnings:
            reader = fmt.reader(source, **fmt.reader_kwargs)
            for msg in reader:
                if warnings.messages:
                    break
                yield msg, f"line {source.line_no}"
    except _PARSE_ERRORS as err:
        raise InputError(
            f"{path}: line {source.line_no}: corrupt {fmt.name} log: {_one_line(err)}"
        ) from None
    if warnings.messages:
        line_no, text = warnings.messages[0]
        raise InputError(f"{path}: line {line_no}: corrupt {fmt.name} log: {text}")


def _iter_binary(
    path: Path, fmt: LogFormat, raw: bytes, notes: list[str]
) -> Iterator[tuple[can.Message, str]]:
    source = _CountingBinary(raw)
    try:
        reader = fmt.reader(source, **fmt.reader_kwargs)
    except _PARSE_ERRORS as err:
        raise InputError(
            f"{path}: byte 0: corrupt {fmt.name} log: bad file header ({_one_line(err)})"
        ) from None
    declared = getattr(reader, "file_size", None)
    if isinstance(declared, int) and declared > len(raw):
        raise InputError(
            f"{path}: byte {len(raw)}: truncated log: the header declares "
            f"{declared} bytes, the file has {len(raw)}"
        )
    if isinstance(declared, int) and declared <= BLF_HEADER_SIZE < len(raw):
        notes.append(
            "file header never finalised (writer killed?): read up to the last "
            "complete container"
        )
    try:
        for msg in reader:
            if source.short_read_at is not None:
                break
            yield msg, f"byte {source.last_read_at}"
    except _PARSE_ERRORS as err:
        if source.offset >= len(raw):
            raise InputError(
                f"{path}: byte {source.last_read_at}: truncated log: the file ends inside "
                f"an object ({_one_line(err)})"
            ) from None
        raise InputError(
            f"{path}: byte {source.last_read_at}: corrupt {fmt.name} log: {_one_line(err)}"
        ) from None
    if source.short_read_at is not None:
        raise InputError(
            f"{path}: byte {source.short_read_at}: truncated log: the file ends inside "
            "an object"
        )


def _iter_by_path(path: Path, fmt: LogFormat) -> Iterator[tuple[can.Message, str]]:
    row = 0
    reader = None
    try:
        reader = fmt.reader(str(path), **fmt.reader_kwargs)
        for msg in reader:
            row += 1
            yield msg, f"row {row}"
    except (*_PARSE_ERRORS, sqlite3.Error) as err:
        raise InputError(f"{path}: row {row + 1}: corrupt {fmt.name} log: {_one_line(err)}") from None
    finally:
        if reader is not None:
            reader.stop()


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
        pairs = _iter_by_path(path, fmt)
    elif fmt.text:
        pairs = _iter_text(path, fmt, raw, notes)
    else:
        pairs = _iter_binary(path, fmt, raw, notes)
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
