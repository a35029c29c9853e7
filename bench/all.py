"""`emb-hil bench all`: every benchmark target in one bounded run, and the documents.

Runs ``emb-hil bench controller``, ``plant`` and ``hil`` one after the other, each as a
child process (``python -m hil.cli bench TARGET ... --json FILE``, the options below;
each target measures its subject and its baseline in the same run), reads their JSON
outputs and turns them into one table of figures, each next to its baseline and their
ratio. Nothing but those JSON files crosses from a target to this module.

* ``--markdown PATH`` writes the benchmark page (docs/benchmarks.md): the method (what
  each figure is, its baseline, how it is measured, the command that reproduces it
  alone), then the results, under one line with the date and time of the run and the
  machine facts read at run time (CPUs, load average, Python and library versions);
* ``--readme PATH`` replaces what lies between the lines ``<!-- bench-table:begin -->``
  and ``<!-- bench-table:end -->`` of that file with the compact table (figure, value,
  baseline, ratio); the rest of the file is kept byte for byte;
* ``--json PATH`` keeps every target's figures, the options and the machine facts;
  ``--from-json PATH`` renders the documents again from such a file without measuring.

Bounds: the full run takes about three minutes (most of it the realtime part of
``bench hil``: 60 s of a control task, then 60 s of the loop on the wall clock);
``--quick`` about half a minute, with short figures only fit to check the tooling.
Each target has a time limit; one that fails or overruns it stops the run (exit 1) and
nothing is written. Bad input (an output in a missing directory, a README without both
markers, an unreadable ``--from-json``) is refused with one line and exit 2 before any
measurement. Files are written through a temporary file in the same directory and a
rename, so an interrupted run leaves the old file whole.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from bench._all_figures import TARGETS
from bench._all_markdown import (
    BEGIN,
    END,
    markdown_page,
    readme_table,
    replace_table,
    split_at_markers,
    write_atomic,
)
from bench._all_run import measure
from firmware_model.errors import InputError
from hil.process.supervisor import raise_on_signals

NAME = "all"
HELP = "every bench target in one bounded run; writes docs/benchmarks.md and the README table"
DESCRIPTION = __doc__


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--markdown", type=Path, metavar="PATH",
                        help="write the benchmark page (method and results), e.g. "
                        "docs/benchmarks.md")
    parser.add_argument("--readme", type=Path, metavar="PATH",
                        help=f"replace the figures table of this file between the lines "
                        f"{BEGIN} and {END}")
    parser.add_argument("--json", type=Path, metavar="PATH",
                        help="write every target's figures, the options and the machine facts")
    source = parser.add_mutually_exclusive_group()
    source.add_argument("--quick", action="store_true",
                        help="short runs (about half a minute): checks the tooling, the "
                        "figures are not fit to quote")
    source.add_argument("--from-json", type=Path, metavar="PATH",
                        help="measure nothing: render from the --json file of an earlier run")
    parser.add_argument("--note", default="", metavar="TEXT",
                        help="one sentence printed under the results' date line, e.g. that "
                        "the machine was shared while measuring")


# ---------------------------------------------------------------------------------------
# input checks (all before any work)


def _check_output(flag: str, path: Path) -> Path:
    real = Path(os.path.realpath(path))
    if not real.parent.is_dir():
        raise InputError(f"{flag} {path}: directory {real.parent} does not exist")
    if real.is_dir():
        raise InputError(f"{flag} {path}: is a directory")
    if not os.access(real.parent, os.W_OK) or (real.exists() and not os.access(real, os.W_OK)):
        raise InputError(f"{flag} {path}: not writable")
    return real


def _read_readme(path: Path) -> str:
    try:
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(f"--readme {path}: no such file") from None
    except (OSError, UnicodeDecodeError) as err:
        raise InputError(f"--readme {path}: cannot read ({err})") from None


def load_results(path: Path) -> dict:
    """An earlier run's ``--json`` file, checked enough to render (InputError if not)."""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(f"--from-json {path}: no such file") from None
    except (OSError, UnicodeDecodeError, ValueError) as err:
        raise InputError(f"--from-json {path}: not a bench all JSON file ({err})") from None
    if not isinstance(data, dict) or not isinstance(data.get("targets"), dict):
        raise InputError(f"--from-json {path}: not a bench all JSON file (no 'targets')")
    missing = [t for t in TARGETS if not isinstance(data["targets"].get(t, {}).get("figures"), dict)]
    if missing or not isinstance(data.get("measured_at"), str):
        raise InputError(f"--from-json {path}: missing {', '.join(missing) or 'measured_at'}")
    return data


# ---------------------------------------------------------------------------------------


def run(args: argparse.Namespace) -> int:
    outputs = {}
    for flag, path in (("--json", args.json), ("--markdown", args.markdown),
                       ("--readme", args.readme)):
        if path is not None:
            outputs[flag] = _check_output(flag, path)
    if len(set(outputs.values())) < len(outputs):
        raise InputError("--json, --markdown and --readme must name different files")
    if args.readme is not None:
        split_at_markers(_read_readme(outputs["--readme"]), str(args.readme))
    if "\n" in args.note:
        raise InputError("--note: one line")
    if args.from_json is not None:
        results = load_results(args.from_json)
        if args.note:
            results["note"] = args.note
    else:
        try:
            with raise_on_signals():
                results = measure(args.quick, args.note,
                                  log=lambda s: print(s, file=sys.stderr, flush=True))
        except RuntimeError as err:
            print(f"emb-hil bench all: {err}; nothing written", file=sys.stderr)
            return 1
    table = readme_table(results)  # also checks every figure is there
    if "--json" in outputs:
        write_atomic(outputs["--json"], json.dumps(results, indent=1) + "\n")
    if "--markdown" in outputs:
        write_atomic(outputs["--markdown"], markdown_page(results))
    if "--readme" in outputs:  # read again: the file may have changed meanwhile
        path = outputs["--readme"]
        write_atomic(path, replace_table(_read_readme(path), results, str(args.readme)))
    print(table, end="")
    for flag, path in outputs.items():
        print(f"wrote {path} ({flag})", file=sys.stderr)
    return 0
