"""Reading a DBC file strictly: what cantools is given, what it says, what it lets pass.

:func:`parse` reads a file once (cached per path and modification time): a prescan
refuses what would make cantools allocate without bound (a 2^32-bit signal, a huge
DLC, a huge file) and what it would silently round (a GenMsgCycleTime of 2.5 ms);
cantools then parses in strict mode with its warnings captured (duplicate frames
only warn there), for the caller to turn into errors. :func:`check_unique` refuses
two frames of one name or identifier. :func:`printable` makes any text of a file
safe for a one-line error: no control character or terminal escape sequence of a
file reaches the terminal. The contract built from the result is
:mod:`firmware_model.com_contract`'s.
"""

from __future__ import annotations

import logging
import re
from collections.abc import Iterator
from contextlib import contextmanager
from decimal import Decimal, InvalidOperation
from functools import lru_cache
from typing import Any

from firmware_model.errors import InputError


MAX_ECHO_CHARS = 240  # longest piece of a file's text quoted in an error line


def printable(text: object, limit: int = MAX_ECHO_CHARS) -> str:
    """``text`` safe to print on one line: every non-printable character (controls,
    ESC, DEL, C1, format and separator characters) as its Python escape (``\\x1b``,
    ``\\n``, ``\\u202e``), at most ``limit`` characters (then ``...``)."""
    out = "".join(ch if ch.isprintable() else repr(ch)[1:-1] for ch in str(text))
    return out if len(out) <= limit else out[: limit - 3] + "..."


MAX_DBC_BYTES = 1_000_000
_SG_FIELD = re.compile(r"^\s*SG_\s.*?:\s*(\d+)\s*\|\s*(\d+)\s*@")
_BO_LINE = re.compile(r"^\s*BO_\s+\d+\s+\S+?\s*:\s*(\d+)")
# cantools truncates an INT attribute's value (2.5 -> 2), so the literal is checked here
_CYCLE_VALUE = re.compile(r'^\s*BA_(?:DEF_DEF_)?\s+"GenMsgCycleTime"\s+(?:BO_\s+(\d+)\s+)?([^;\s]+)\s*;')


def prescan(path: str, task_period_ms: int) -> None:
    """Reject what would make the parser allocate without bound (a 2^32-bit signal,
    a huge DLC, a huge file) and what it would silently round (a GenMsgCycleTime of
    2.5 ms) before cantools sees it."""
    where = printable(path)
    with open(path, "rb") as fh:
        raw = fh.read(MAX_DBC_BYTES + 1)
    if len(raw) > MAX_DBC_BYTES:
        raise InputError(f"{where}: larger than {MAX_DBC_BYTES} bytes, not a bus contract")
    for lineno, line in enumerate(raw.decode("cp1252", errors="replace").splitlines(), start=1):
        m = _SG_FIELD.match(line)
        if m and (int(m.group(1)) >= 512 or not 1 <= int(m.group(2)) <= 64):
            raise InputError(f"{where}: line {lineno}: signal bit field {m.group(1)}|{m.group(2)} is impossible on CAN")
        m = _BO_LINE.match(line)
        if m and int(m.group(1)) > 64:
            raise InputError(f"{where}: line {lineno}: DLC {m.group(1)} is impossible on CAN")
        m = _CYCLE_VALUE.match(line)
        if m:
            try:
                value = Decimal(m.group(2))
            except InvalidOperation:
                continue  # not a number: cantools reports the syntax
            if value.is_finite() and value != value.to_integral_value():
                frame = f"frame ID {m.group(1)}" if m.group(1) else "default"
                raise InputError(f"{where}: line {lineno}: GenMsgCycleTime {printable(m.group(2))} ms "
                                 f"({frame}) is not a multiple of the {task_period_ms} ms ECU task")


class _Captured(logging.Handler):
    """Collects the log records of cantools' loggers while one file is parsed."""

    def __init__(self) -> None:
        super().__init__(logging.WARNING)
        self.records: list[logging.LogRecord] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.records.append(record)


@contextmanager
def cantools_warnings() -> Iterator[list[logging.LogRecord]]:
    """Capture cantools' warnings (duplicate frames, ...) instead of letting them reach
    stderr; the caller turns them into errors."""
    logger = logging.getLogger("cantools")
    handler = _Captured()
    saved = (logger.level, logger.propagate)
    logger.addHandler(handler)
    logger.setLevel(logging.WARNING)
    logger.propagate = False
    try:
        yield handler.records
    finally:
        logger.removeHandler(handler)
        logger.setLevel(saved[0])
        logger.propagate = saved[1]


def parser_message(err: BaseException) -> str:
    """cantools' message for a file it refused, on one line and printable."""
    cause = getattr(err, "e_dbc", None) or err  # UnsupportedDatabaseFormatError wraps it
    text = re.sub(r"\s*\n\s*", " ", str(cause).strip())
    return printable(text) if text else f"{type(cause).__name__} while parsing"


def check_unique(where: str, messages) -> None:  # type: ignore[no-untyped-def]
    """One frame per name and per identifier (cantools only warns and shadows one)."""
    by_name: dict[str, Any] = {}
    by_id: dict[tuple[int, bool], Any] = {}
    for message in messages:
        other = by_name.get(message.name)
        if other is not None:
            raise InputError(f"{where}: frame name {printable(message.name)} is defined twice "
                             f"(IDs {other.frame_id:#05x} and {message.frame_id:#05x})")
        by_name[message.name] = message
        key = (message.frame_id, bool(message.is_extended_frame))
        other = by_id.get(key)
        if other is not None:
            raise InputError(f"{where}: frames {printable(other.name)} and {printable(message.name)} "
                             f"have the same ID {message.frame_id:#05x}")
        by_id[key] = message


@lru_cache(maxsize=8)
def parse(path: str, _mtime_ns: int, task_period_ms: int):  # type: ignore[no-untyped-def]
    """The prescanned file parsed by cantools in strict mode, and its warnings."""
    import cantools  # start-up only; the task path never touches cantools

    prescan(path, task_period_ms)
    with cantools_warnings() as records:
        try:
            db = cantools.database.load_file(path, database_format="dbc", strict=True)
        except Exception as err:  # cantools raises many types; all mean "bad DBC"
            raise InputError(f"{printable(path)}: not a valid DBC: {parser_message(err)}") from None
    return db, tuple(printable(r.getMessage()) for r in records)
