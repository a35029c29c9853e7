"""SIGINT and SIGTERM held back over a few lines that must not be cut in two.

A command turns SIGINT and SIGTERM into an exception (:mod:`hil.cli`,
:func:`hil.process.supervisor.raise_on_signals`) so that its ``finally`` blocks clean up.
A few steps cannot take an exception in their middle:

* creating a file or a directory and recording its name for the clean-up (a signal
  between the two leaves a file nobody removes);
* starting a child process: ``subprocess.Popen`` forks, and the interpreter runs its
  at-fork hooks (``logging`` releases its lock there) with exceptions ignored, so a
  signal raised in a hook is lost and the lock stays taken: the command then hangs in
  its next log call instead of stopping.

Within :func:`deferred_signals` those signals are recorded, not acted on; on the way out
the previous handlers are put back and each signal that arrived is raised again, once,
so it reaches them right after the block.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator, Sequence

DEFERRED_SIGNALS = (signal.SIGINT, signal.SIGTERM)


@contextlib.contextmanager
def deferred_signals(signums: Sequence[int] = DEFERRED_SIGNALS) -> Iterator[None]:
    """Hold ``signums`` back within the block (main thread; elsewhere Python delivers no
    signal anyway and the block runs as is), then deliver those that arrived."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    arrived: list[int] = []

    def hold(signum: int, _frame: object) -> None:
        arrived.append(signum)

    previous: dict[int, object] = {}
    try:
        for s in signums:
            previous[s] = signal.signal(s, hold)
        yield
    finally:
        try:
            for s, handler in previous.items():
                signal.signal(s, signal.SIG_DFL if handler is None else handler)  # type: ignore[arg-type]
        finally:
            for s, handler in previous.items():  # a restored handler raised in the loop above
                if signal.getsignal(s) is hold:
                    signal.signal(s, signal.SIG_DFL if handler is None else handler)  # type: ignore[arg-type]
            for s in dict.fromkeys(arrived):
                signal.raise_signal(s)
