"""`emb-hil bench NAME`: run one benchmark (targets are the modules of bench).

Every target's files are checked before it measures anything (:mod:`hil.outputs`):
the outputs it has among ``--json``, ``--markdown`` and ``--readme`` (writable, in a
directory that exists, distinct from each other and from the inputs), the inputs among
``--from-json`` and ``--params`` (readable files). A target may check more itself.
An ``OSError`` that names no file (a full disk at a flush) is one line naming the
target's outputs, exit code 1.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from types import ModuleType

from hil.registry import add_subcommands

NAME = "bench"
HELP = "measure speed: real-time factors, speed-ups and per-step costs against a baseline"
DESCRIPTION = (
    "Run a benchmark. Each target measures its subject and a baseline in the same run\n"
    "and reports both absolute figures and their ratio (the machines are shared and noisy)."
)

#: argparse destinations of the targets' files, by role
OUTPUTS = ("json", "markdown", "readme")
INPUTS = ("from_json", "params")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_subcommands(parser, "bench", "target", wrap=checked)


def _flag(dest: str) -> str:
    return "--" + dest.replace("_", "-")


def check_files(args: argparse.Namespace) -> None:
    """The target's inputs and outputs (see the module docstring); InputError."""
    from hil.outputs import PathCheck

    paths = PathCheck()
    for dest in INPUTS:
        paths.input(_flag(dest), getattr(args, dest, None))
    for dest in OUTPUTS:
        paths.output(_flag(dest), getattr(args, dest, None))
    paths.check()


def checked(module: ModuleType) -> Callable[[argparse.Namespace], int]:
    """``module.run`` behind :func:`check_files`."""

    def run(args: argparse.Namespace) -> int:
        check_files(args)
        try:
            return int(module.run(args) or 0)
        except OSError as err:
            if err.filename is not None:
                raise  # it names its file (hil.cli prints it as one line)
            given = [f"{_flag(d)} {getattr(args, d)}" for d in OUTPUTS
                     if getattr(args, d, None) is not None]
            if not given:
                raise
            where = given[0] if len(given) == 1 else "one of " + ", ".join(given)
            print(f"emb-hil: error: {where}: cannot write ({err.strerror or err})",
                  file=sys.stderr)
            return 1

    return run


def run(args: argparse.Namespace) -> int:
    raise AssertionError("unreachable: the target's own handler runs")  # pragma: no cover
