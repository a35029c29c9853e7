"""Child processes of a run: start, watch, stop; no process left behind.

:class:`Supervisor` owns the invariants:

* every child is started as ``sys.executable -m MODULE ...`` (same interpreter and
  venv) in its own process group (a Ctrl-C at the terminal reaches the run only; the
  run then stops the children in order);
* on Linux each child gets ``PR_SET_PDEATHSIG = SIGKILL``, so even a ``kill -9`` of
  the run takes its children with it;
* :meth:`Supervisor.poll` reports a child that exited without being asked, with its
  exit code;
* :meth:`Supervisor.stop_all` (also on ``__exit__``) sends SIGTERM, waits a bounded
  time, then SIGKILLs and reaps every child; it is idempotent.

:func:`raise_on_signals` turns SIGTERM (and SIGINT) into :class:`Interrupted` so that
``finally`` blocks and context managers close logs and stop children.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO

from hil.process.signals import deferred_signals


class Interrupted(KeyboardInterrupt):
    """Raised in the main thread when SIGINT or SIGTERM arrives."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum

    @property
    def exit_code(self) -> int:
        return 128 + self.signum


@contextlib.contextmanager
def raise_on_signals(
    signums: Sequence[int] = (signal.SIGINT, signal.SIGTERM),
) -> Iterator[None]:
    """Within the block, the given signals raise :class:`Interrupted` (main thread)."""

    def handler(signum: int, _frame: object) -> None:
        raise Interrupted(signum)

    previous = {s: signal.signal(s, handler) for s in signums}
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


def _load_prctl():  # noqa: ANN202
    """libc's prctl, resolved once in the parent (nothing may be looked up, imported
    or spawned between fork and exec)."""
    if not sys.platform.startswith("linux"):
        return None
    try:
        return ctypes.CDLL(None, use_errno=True).prctl
    except (OSError, AttributeError):
        return None


_PRCTL = _load_prctl()
_PR_SET_PDEATHSIG = 1
_SIGKILL = int(signal.SIGKILL)


def _pdeathsig_preexec() -> None:  # pragma: no cover - runs in the child
    """Ask Linux to SIGKILL this child when its parent dies."""
    if _PRCTL is not None:
        _PRCTL(_PR_SET_PDEATHSIG, _SIGKILL, 0, 0, 0)


@dataclass(frozen=True)
class ChildExit:
    """A child that has exited: its name, exit code and whether we asked it to stop."""

    name: str
    pid: int
    returncode: int
    requested: bool

    def describe(self) -> str:
        code = self.returncode
        how = f"killed by {signal.Signals(-code).name}" if code < 0 else f"exit code {code}"
        return f"node {self.name} (pid {self.pid}) exited with {how}"


class Child:
    """One supervised process."""

    def __init__(self, name: str, popen: subprocess.Popen, log_path: Path | None) -> None:
        self.name = name
        self.popen = popen
        self.log_path = log_path
        self.stop_requested = False

    @property
    def pid(self) -> int:
        return self.popen.pid

    def poll(self) -> int | None:
        return self.popen.poll()

    def log_tail(self, lines: int = 8) -> str:
        """Last lines of the child's stderr log ('' when none)."""
        if self.log_path is None or not self.log_path.exists():
            return ""
        text = self.log_path.read_text(errors="replace").strip().splitlines()
        return "\n".join(text[-lines:])


class Supervisor:
    """Starts children, reports unexpected exits, stops all of them on exit."""

    def __init__(self, log_dir: Path | None = None) -> None:
        self.log_dir = log_dir
        self.children: list[Child] = []
        self._reported: set[int] = set()

    def __enter__(self) -> Supervisor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop_all()

    def start(
        self,
        name: str,
        module: str,
        args: Sequence[str] = (),
        *,
        stdout: IO | int | None = subprocess.DEVNULL,
        env: dict[str, str] | None = None,
    ) -> Child:
        """Start ``sys.executable -m module *args``; stderr goes to ``log_dir/name.err``."""
        argv = [sys.executable, "-m", module, *args]
        log_path = None
        stderr: IO | int = subprocess.DEVNULL
        log_file = None
        if self.log_dir is not None:
            log_path = Path(self.log_dir) / f"{name}.err"
            log_file = open(log_path, "wb")  # noqa: SIM115 - closed below
            stderr = log_file
        # a signal in the middle of the fork would be lost (hil.process.signals), and
        # one between the fork and the append would leave a child nobody stops
        with deferred_signals():
            try:
                popen = subprocess.Popen(
                    argv,
                    stdin=subprocess.DEVNULL,
                    stdout=stdout,
                    stderr=stderr,
                    env=env,
                    process_group=0,
                    preexec_fn=_pdeathsig_preexec if _PRCTL is not None else None,
                )
            finally:
                if log_file is not None:
                    log_file.close()  # the child holds its own descriptor
            child = Child(name, popen, log_path)
            self.children.append(child)
        return child

    def poll(self) -> list[ChildExit]:
        """Children that exited since the last poll, unexpected ones included."""
        exits = []
        for child in self.children:
            code = child.poll()
            if code is not None and child.pid not in self._reported:
                self._reported.add(child.pid)
                exits.append(ChildExit(child.name, child.pid, code, child.stop_requested))
        return exits

    def unexpected_exits(self) -> list[ChildExit]:
        """Exits (since the last poll) of children nobody asked to stop."""
        return [e for e in self.poll() if not e.requested]

    def alive(self) -> list[Child]:
        return [c for c in self.children if c.poll() is None]

    def stop(self, child: Child, timeout_s: float = 3.0) -> int:
        """SIGTERM ``child``, wait up to ``timeout_s``, then SIGKILL; return its code."""
        child.stop_requested = True
        if child.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                child.popen.send_signal(signal.SIGTERM)
            try:
                return child.popen.wait(timeout=timeout_s)
            except subprocess.TimeoutExpired:
                with contextlib.suppress(ProcessLookupError):
                    child.popen.kill()
        return child.popen.wait(timeout=10.0)

    def stop_all(
        self, timeout_s: float = 3.0, children: Sequence[Child] | None = None
    ) -> dict[str, int]:
        """Stop ``children`` (default: every child) together: SIGTERM to all, newest
        first, then wait up to ``timeout_s`` in all, then SIGKILL; return exit codes."""
        chosen = list(self.children if children is None else children)
        for child in chosen:
            child.stop_requested = True
        for child in reversed(chosen):
            if child.poll() is None:
                with contextlib.suppress(ProcessLookupError):
                    child.popen.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + timeout_s
        codes: dict[str, int] = {}
        for child in reversed(chosen):
            remaining = max(0.0, deadline - time.monotonic())
            try:
                codes[child.name] = child.popen.wait(timeout=remaining)
            except subprocess.TimeoutExpired:
                with contextlib.suppress(ProcessLookupError):
                    child.popen.kill()
                codes[child.name] = child.popen.wait(timeout=10.0)
        return codes


def wait_for_files(
    paths: Sequence[Path],
    timeout_s: float,
    children: Sequence[Child] = (),
    poll_s: float = 0.02,
) -> list[Path]:
    """Wait until every path exists; return the missing ones after ``timeout_s``.

    Stops early (returning the missing paths) when one of ``children`` has exited.
    """
    deadline = time.monotonic() + timeout_s
    while True:
        missing = [p for p in paths if not os.path.exists(p)]
        if not missing or time.monotonic() >= deadline:
            return missing
        if any(c.poll() is not None for c in children):
            return missing
        time.sleep(poll_s)
