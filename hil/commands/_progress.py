"""Progress of a long command on stderr, the one way every command shows it.

On a terminal: a tqdm bar (redrawn in place). Anywhere else (a CI log, a file, a pipe):
a plain line ``LABEL: DONE/TOTAL UNIT (PCT %)`` at most every ``every_s`` seconds, never
a carriage return, so a redirected stderr reads as lines. ``enabled=False``: nothing.
The library functions take a ``progress(done, total)`` callback; :meth:`Progress.update`
is one.
"""

from __future__ import annotations

import sys
import time
from typing import Any, TextIO

DEFAULT_EVERY_S = 2.0  # plain lines: at most one per this many seconds


class Progress:
    """See the module docstring; a context manager (closing ends the bar)."""

    def __init__(self, label: str, total: int | None = None, unit: str = "",
                 *, enabled: bool = True, stream: TextIO | None = None,
                 every_s: float = DEFAULT_EVERY_S) -> None:
        self.label = label
        self.total = total
        self.unit = unit
        self.stream = sys.stderr if stream is None else stream
        self.enabled = enabled
        self.every_s = every_s
        self._next_line = time.monotonic() + every_s
        self._bar: Any = None
        self._note = ""
        if enabled and _is_terminal(self.stream):
            from tqdm import tqdm

            self._bar = tqdm(total=total, desc=label, unit=f" {unit}" if unit else "it",
                             file=self.stream, leave=False, dynamic_ncols=True)

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def update(self, done: int, total: int | None = None, note: str = "") -> None:
        """``done`` of ``total`` (default: the one given at construction) are done."""
        if not self.enabled:
            return
        if total is not None:
            self.total = total
        if self._bar is not None:
            if total is not None and self._bar.total != total:
                self._bar.total = total
            if note and note != self._note:
                self._note = note
                self._bar.set_postfix_str(note, refresh=False)
            self._bar.update(done - self._bar.n)  # redrawn at most every 0.1 s (tqdm)
            return
        now = time.monotonic()
        if now < self._next_line:
            return
        self._next_line = now + self.every_s
        print(self.line(done, note), file=self.stream, flush=True)

    def line(self, done: int, note: str = "") -> str:
        """The plain line for ``done``."""
        unit = f" {self.unit}" if self.unit else ""
        if self.total:
            text = f"{self.label}: {done}/{self.total}{unit} ({100 * done // self.total} %)"
        else:
            text = f"{self.label}: {done}{unit}"
        return f"{text} {note}" if note else text

    def close(self) -> None:
        """End the bar (a terminal's line is cleared); plain lines need no end."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None


def _is_terminal(stream: TextIO) -> bool:
    try:
        return stream.isatty()
    except (AttributeError, ValueError):
        return False
