"""The ``emb-hil`` command line.

Subcommands are the modules of :mod:`hil.commands` and those of the entry point group
``emb_hil.commands`` (``emb-hil bench`` comes from there; see :mod:`hil.registry`).
Invariants owned here, for every subcommand:

* bad input (:class:`firmware_model.errors.InputError`, a wrong flag, an unreadable
  file) prints one line ``emb-hil: error: ...`` on stderr and exits 2, no traceback;
* Ctrl-C exits 130, SIGTERM 143 (when the command turned it into
  :class:`hil.process.supervisor.Interrupted`), after the command's own cleanup ran (commands
  close their logs in ``finally`` blocks / context managers);
* a closed stdout (``emb-hil ... | head``) ends the command quietly;
* the command's return value is the exit code.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence

from firmware_model.errors import InputError
from hil.registry import add_subcommands


COMMAND_ENTRY_POINTS = "emb_hil.commands"


class OneLineErrorParser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors are one line and exit code 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {' '.join(message.split())}\n")


def build_parser() -> argparse.ArgumentParser:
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
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.handler(args) or 0)
    except InputError as err:
        print(f"emb-hil: error: {err}", file=sys.stderr)
        return 2
    except (FileNotFoundError, IsADirectoryError, PermissionError) as err:
        print(f"emb-hil: error: {err.filename}: {err.strerror}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as err:
        print("emb-hil: interrupted", file=sys.stderr)
        return int(getattr(err, "exit_code", 130))
    except BrokenPipeError:
        # Nothing more can be written to stdout: silence the interpreter's own flush.
        sys.stdout = open(os.devnull, "w")  # noqa: SIM115
        return 0


if __name__ == "__main__":
    sys.exit(main())
