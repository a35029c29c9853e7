"""The model of a CAN log read back: :class:`CanLog`, its frames :class:`LoggedFrame`.

Frames keep file order; ``time_s`` is seconds since the log's first frame whatever the
format stored; ``position`` says where a frame is in the file (``line N`` for text
formats, ``byte N`` for binary ones, ``row N`` for databases).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any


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
