"""The ``emb-hil`` command line.

Subcommands are the modules of :mod:`hil.commands` and those of the entry point group
``emb_hil.commands`` (``emb-hil bench`` comes from there; see :mod:`hil.registry`).
Invariants owned here, for every subcommand:

* bad input (:class:`firmware_model.errors.InputError`, a wrong flag, an unreadable
  file) prints one line ``emb-hil: error: ...`` on stderr and exits 2, no traceback;
  commands check every input and output before any work (:mod:`hil.outputs`);
* an I/O error that escapes a command (a full disk, a vanished directory) is one line
  naming the file, exit 1;
* SIGINT exits 130 and SIGTERM 143, at any moment: the handlers are installed before
  anything else is imported (this module's top level imports only a few modules
  of the standard library), a signal raises :class:`Interrupted` in the main
  thread, and the command's cleanup (``finally`` blocks, context managers; the run's
  own :func:`hil.process.supervisor.raise_on_signals`) runs on the way out;
* a closed stdout (``emb-hil ... | head``) ends the command quietly;
* the command's return value is the exit code; run as the program (``main()``), the
  process then ends without the interpreter's teardown (:func:`_end_process`).
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import threading
from collections.abc import Callable, Sequence

COMMAND_ENTRY_POINTS = "emb_hil.commands"
SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM arrived; ``exit_code`` is 128 + the signal number."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.exit_code = 128 + signum


def _raise(signum: int, _frame: object) -> None:
    raise Interrupted(signum)


def _exit_now(signum: int, _frame: object) -> None:
    """After the command: nothing is left to clean up, end at once with 128 + signal."""
    os._exit(128 + signum)


class OneLineErrorParser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors are one line and exit code 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {' '.join(message.split())}\n")


def _install(handler: Callable[[int, object], None] | int) -> dict[int, object]:
    """Set ``handler`` for SIGINT and SIGTERM; the previous ones (none off the main
    thread, where Python allows no handlers)."""
    if threading.current_thread() is not threading.main_thread():
        return {}
    return {s: signal.signal(s, handler) for s in SIGNALS}


def build_parser() -> argparse.ArgumentParser:
    """The parser of every subcommand (their arguments are added when chosen)."""
    from hil.registry import add_subcommands

    parser = OneLineErrorParser(
        prog="emb-hil",
        description=(
            "Hardware-in-the-loop toolkit for an Electro-Mechanical Brake corner: "
            "the nonlinear plant, the integer fuzzy ECU, the CAN contract (DBC), "
            "multi-process runs over python-can, logging, replay and fault injection."
        ),
    )
    add_subcommands(parser, "hil.commands", "command", COMMAND_ENTRY_POINTS)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run one command and return its exit code; ``argv`` None: the process's own
    command line, and then the process ends here, without the interpreter's teardown
    (see :func:`_end_process`)."""
    previous = _install(_raise)
    try:
        code = _main(argv)
    except KeyboardInterrupt as err:  # a signal between the handlers in _main
        code = int(getattr(err, "exit_code", 130))
    if argv is None:
        _end_process(code)
    for s, h in previous.items():
        signal.signal(s, h)  # type: ignore[arg-type]
    return code


def _end_process(code: int) -> None:
    """Flush stdout and stderr and end the process with ``code``. Every output of a
    command is closed by the command itself (context managers, ``finally``), so the
    interpreter's teardown has nothing left to save and only costs time: with numba's
    compiled code loaded it takes a few tenths of a second (`emb-hil bench startup`)."""
    _install(_exit_now)  # a signal while flushing: its exit code, no traceback
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed pipe, a full disk: nothing more to say
            pass
    os._exit(code)


def _main(argv: Sequence[str] | None) -> int:
    try:
        from firmware_model.errors import InputError

        try:
            args = build_parser().parse_args(argv)  # a flag's own check: InputError
            return int(args.handler(args) or 0)
        except InputError as err:
            print(f"emb-hil: error: {err}", file=sys.stderr)
            return 2
        except (FileNotFoundError, IsADirectoryError, PermissionError) as err:
            print(f"emb-hil: error: {err.filename}: {err.strerror}", file=sys.stderr)
            return 2
        except BrokenPipeError:
            # Nothing more can be written to stdout: silence the interpreter's own flush.
            sys.stdout = open(os.devnull, "w")  # noqa: SIM115
            return 0
        except OSError as err:  # a full disk, an I/O error: the work is done or lost
            where = f"{err.filename}: " if err.filename else ""
            print(f"emb-hil: error: {where}{err.strerror or err}", file=sys.stderr)
            return 1
    except KeyboardInterrupt as err:
        _install(signal.SIG_IGN)  # a second Ctrl-C while reporting the first: no traceback
        try:
            print("emb-hil: interrupted", file=sys.stderr)
        except OSError:
            pass
        return int(getattr(err, "exit_code", 130))


if __name__ == "__main__":
    sys.exit(main())
