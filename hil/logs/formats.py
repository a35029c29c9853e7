"""The log formats by file suffix, and how each is read through python-can's reader.

:data:`LOG_FORMATS` maps a suffix to a :class:`LogFormat`: python-can's own reader
class, and whether the file is text, binary or read by path. :func:`iter_text`,
:func:`iter_binary` and :func:`iter_by_path` drive that reader over the file's bytes
and yield each message with its position (``line N``, ``byte N``, ``row N``); they turn
what python-can tolerates or raises into one-line
:class:`firmware_model.errors.InputError` errors:

* a text log whose last line has no end of line is truncated; a warning python-can's
  reader logs while it drops a bad line is a corrupt log; an ASC log without its
  ``End TriggerBlock`` is noted (read up to its last complete line);
* a BLF file shorter than its header declares, or ending inside an object, is
  truncated; one whose header was never finalised is noted (read up to its last
  complete container);
* any parse error python-can raises (:data:`PARSE_ERRORS`) is a corrupt log.
"""

from __future__ import annotations

import logging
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
# asammdf extra, not a dependency of this project).

NEWLINE = b"\n"

#: Exceptions python-can's readers raise on malformed content.
PARSE_ERRORS: tuple[type[BaseException], ...] = (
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


def iter_text(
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
    except PARSE_ERRORS as err:
        raise InputError(
            f"{path}: line {source.line_no}: corrupt {fmt.name} log: {_one_line(err)}"
        ) from None
    if warnings.messages:
        line_no, text = warnings.messages[0]
        raise InputError(f"{path}: line {line_no}: corrupt {fmt.name} log: {text}")


def iter_binary(
    path: Path, fmt: LogFormat, raw: bytes, notes: list[str]
) -> Iterator[tuple[can.Message, str]]:
    source = _CountingBinary(raw)
    try:
        reader = fmt.reader(source, **fmt.reader_kwargs)
    except PARSE_ERRORS as err:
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
    except PARSE_ERRORS as err:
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


def iter_by_path(path: Path, fmt: LogFormat) -> Iterator[tuple[can.Message, str]]:
    row = 0
    reader = None
    try:
        reader = fmt.reader(str(path), **fmt.reader_kwargs)
        for msg in reader:
            row += 1
            yield msg, f"row {row}"
    except (*PARSE_ERRORS, sqlite3.Error) as err:
        raise InputError(f"{path}: row {row + 1}: corrupt {fmt.name} log: {_one_line(err)}") from None
    finally:
        if reader is not None:
            reader.stop()
