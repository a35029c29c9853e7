"""CAN logs in python-can formats chosen by file suffix.

Registry (suffix -> python-can writer, flush policy):

======  =====================  ====================================================
suffix  writer                 durability
======  =====================  ====================================================
.asc    can.ASCWriter          text; flushed after every frame, so a run killed
                               with SIGKILL leaves a file readable to its last frame
.log    can.CanutilsLogWriter  candump -L text (``cantools decode`` reads it);
                               flushed after every frame
.blf    can.BLFWriter          binary, compressed containers; complete when closed
                               (closed on every exit path we can see: normal end,
                               exceptions, SIGINT, SIGTERM)
======  =====================  ====================================================

:class:`CanLog` is a context manager; :meth:`CanLog.close` is idempotent. Messages
are written as received (``is_rx`` True) on channel ``channel`` when the bus gives
none (python-can-remote gives None).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import can

from firmware_model.errors import InputError


@dataclass(frozen=True)
class LogFormat:
    """How one suffix is written."""

    suffix: str
    make: Callable[[Path], Any]
    flush_each_frame: bool


def _asc(path: Path) -> can.ASCWriter:
    return can.ASCWriter(str(path), channel=1)


def _candump(path: Path) -> can.CanutilsLogWriter:
    return can.CanutilsLogWriter(str(path), channel="can0")


def _blf(path: Path) -> can.BLFWriter:
    return can.BLFWriter(str(path))


FORMATS: dict[str, LogFormat] = {
    f.suffix: f
    for f in (
        LogFormat(".asc", _asc, True),
        LogFormat(".log", _candump, True),
        LogFormat(".blf", _blf, False),
    )
}


def log_format(path: str | Path) -> LogFormat:
    """The registered format for ``path``'s suffix, else InputError."""
    suffix = Path(path).suffix.lower()
    if suffix not in FORMATS:
        known = ", ".join(sorted(FORMATS))
        raise InputError(f"log {path}: unsupported suffix {suffix or '(none)'!r} (use {known})")
    return FORMATS[suffix]


class CanLog:
    """A python-can writer that is flushed per its format and always closed."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.format = log_format(self.path)
        if not self.path.parent.is_dir():
            raise InputError(f"log {self.path}: directory {self.path.parent} does not exist")
        self._writer = self.format.make(self.path)
        self.frames = 0
        self.closed = False

    def __enter__(self) -> CanLog:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def write(self, msg: can.Message) -> None:
        """Append one frame (flushed to the OS for text formats)."""
        if self.closed:
            raise ValueError(f"log {self.path} is closed")
        self._writer.on_message_received(msg)
        self.frames += 1
        if self.format.flush_each_frame:
            self._writer.file.flush()

    def close(self) -> None:
        """Finish and close the file; safe to call more than once."""
        if not self.closed:
            self.closed = True
            self._writer.stop()


def read_log(path: str | Path) -> Iterator[can.Message]:
    """Frames of a log written by :class:`CanLog` (python-can LogReader)."""
    log_format(path)
    return iter(can.LogReader(str(path)))


class CanLogs:
    """Several logs written with the same frames (e.g. ``--log a.asc --log a.blf``)."""

    def __init__(self, paths: tuple[str | Path, ...] | list[str | Path]) -> None:
        for p in paths:
            log_format(p)
        self.logs: list[CanLog] = []
        try:
            for p in paths:
                self.logs.append(CanLog(p))
        except BaseException:
            self.close()
            raise

    def __enter__(self) -> CanLogs:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def write(self, msg: can.Message) -> None:
        for log in self.logs:
            log.write(msg)

    def close(self) -> None:
        for log in self.logs:
            log.close()
