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

A write that fails (a full disk, an I/O error) ends that log, not the run: the file is
cut back to the end of its last complete frame (text formats) or container (BLF), so it
reads to its last frame; :attr:`CanLog.error` says what happened and later frames are
counted in :attr:`CanLog.dropped`. :func:`opened_logs` collects the logs opened within
a block, so that the command can name a failed one (exit code 1) after the run.
Importing this module does not import python-can (the suffix checks of
:mod:`hil.outputs` need only :data:`FORMATS`).
"""

from __future__ import annotations

import contextlib
import os
import stat
from collections.abc import Callable, Iterator
from contextvars import ContextVar
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from firmware_model.errors import InputError

if TYPE_CHECKING:
    import can


@dataclass(frozen=True)
class LogFormat:
    """How one suffix is written."""

    suffix: str
    make: Callable[[Path], Any]
    flush_each_frame: bool


def _asc(path: Path) -> can.ASCWriter:
    import can

    return can.ASCWriter(str(path), channel=1)


def _candump(path: Path) -> can.CanutilsLogWriter:
    import can

    return can.CanutilsLogWriter(str(path), channel="can0")


def _blf(path: Path) -> can.BLFWriter:
    import can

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


#: the CanLog objects opened inside an :func:`opened_logs` block (None: not collected)
_OPENED: ContextVar[list[CanLog] | None] = ContextVar("emb_hil_opened_logs", default=None)


@contextlib.contextmanager
def opened_logs() -> Iterator[list[CanLog]]:
    """The :class:`CanLog` objects opened within the block (to read their ``error``)."""
    opened: list[CanLog] = []
    token = _OPENED.set(opened)
    try:
        yield opened
    finally:
        _OPENED.reset(token)


class CanLog:
    """A python-can writer that is flushed per its format and always closed."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.format = log_format(self.path)
        if not self.path.parent.is_dir():
            raise InputError(f"log {self.path}: directory {self.path.parent} does not exist")
        self.frames = 0
        self.dropped = 0  # frames not written after a failed write
        self.error: str | None = None  # why the log ended early (a failed write)
        self.closed = False
        self._good_bytes = 0  # the file ends with a complete frame (or its header) here
        self._buffered = 0  # the writer's file position, buffer included
        collector = _OPENED.get()
        if collector is not None:
            collector.append(self)
        self._writer: Any = None
        try:
            self._writer = self.format.make(self.path)
            self._writer.file.flush()  # the format's header: a log that reads as empty
            self._good_bytes = self._os_position()
            self._buffered = self._writer.file.tell()
        except OSError as err:
            self._fail(err)

    def __enter__(self) -> CanLog:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _os_position(self) -> int:
        """Bytes of the file the OS has (right after a flush: all of it)."""
        try:
            return os.lseek(self._writer.file.fileno(), 0, os.SEEK_CUR)
        except (AttributeError, OSError, ValueError):
            return 0

    def write(self, msg: can.Message) -> None:
        """Append one frame (flushed to the OS for text formats); after a failed write
        the frame is counted in ``dropped``."""
        if self.error is not None:
            self.dropped += 1
            return
        if self.closed:
            raise ValueError(f"log {self.path} is closed")
        try:
            self._writer.on_message_received(msg)
            if self.format.flush_each_frame:
                self._writer.file.flush()
                self._good_bytes = self._os_position()
            else:
                position = self._writer.file.tell()
                if position != self._buffered:  # a container went to the file's buffer
                    self._writer.file.flush()
                    self._buffered = position
                    self._good_bytes = self._os_position()
        except OSError as err:
            self._fail(err)
            self.dropped += 1
            return
        self.frames += 1

    def _fail(self, err: OSError) -> None:
        """End the log after a failed write: close the file, cut it back to its last
        complete frame (a regular file only), remember why."""
        kept = (f"{self.frames} frames kept, the file ends with the last complete one"
                if self.format.flush_each_frame
                else "the file ends with its last complete container (the frames after it "
                "were still in memory)")
        self.error = f"cannot write ({err.strerror or err}); {kept}"
        self.closed = True
        file = getattr(self._writer, "file", None)
        with contextlib.suppress(OSError, ValueError, AttributeError):
            file.close()  # type: ignore[union-attr] - its buffer cannot be written either
        with contextlib.suppress(OSError):
            if stat.S_ISREG(os.stat(self.path).st_mode):
                os.truncate(self.path, self._good_bytes)

    def close(self) -> None:
        """Finish and close the file; safe to call more than once. A failure of the
        final write (BLF's last container, its header) ends the log as a failed write."""
        if not self.closed:
            try:
                self._writer.stop()
            except OSError as err:
                self._fail(err)
            self.closed = True


def read_log(path: str | Path) -> Iterator[can.Message]:
    """Frames of a log written by :class:`CanLog` (python-can LogReader)."""
    import can

    log_format(path)
    return iter(can.LogReader(str(path)))


class CanLogs:
    """Several logs written with the same frames (e.g. ``--log a.asc --log a.blf``);
    one that fails does not stop the others."""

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

    @property
    def errors(self) -> dict[Path, str]:
        """Path -> why, for every log that ended early."""
        return {log.path: log.error for log in self.logs if log.error is not None}

    def write(self, msg: can.Message) -> None:
        for log in self.logs:
            log.write(msg)

    def close(self) -> None:
        for log in self.logs:
            log.close()
