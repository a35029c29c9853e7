"""`emb-hil fuzzy build|check`: generate / verify the ECU's fuzzy lookup table."""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable
from pathlib import Path

NAME = "fuzzy"
HELP = "build the integer fuzzy lookup table (JSON + C header) from the design file, or check it"
DESCRIPTION = (
    "build: sample the float reference of the design (default\n"
    "firmware_model/fuzzy_design.toml) at power-of-two breakpoints, write the table as\n"
    "JSON (loaded by the ECU model, CRC-checked) and as a C header beside it.\n"
    "check: verify that a table's CRC is intact and that it matches the design.\n"
    "Files are checked before the build (exit 2); a table that cannot be written is one\n"
    "line and exit code 1, and the previous files stay as they were."
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from firmware_model.fuzzy_tables import DEFAULT_TABLE_PATH

    sub = parser.add_subparsers(dest="verb", metavar="{build,check}")
    sub.required = True
    for verb, help_text in (("build", "generate the table artifacts"),
                            ("check", "verify a table against its CRC and the design")):
        child = sub.add_parser(verb, help=help_text, description=help_text)
        child.add_argument("--design", metavar="FILE", help="design TOML (default: packaged)")
        child.add_argument("--out" if verb == "build" else "--table", metavar="PATH",
                           default=str(DEFAULT_TABLE_PATH),
                           help=f"table JSON (default: {DEFAULT_TABLE_PATH}); "
                           "the C header is written beside it with suffix .h")


def _write_pair(json_path: Path, write: Callable[[Path], object]) -> None:
    """``write(path)`` writes ``path`` and ``path.with_suffix('.h')``; done in a temporary
    directory beside them (same names, so the header's include guard is the real one),
    then moved into place: a failed write leaves the previous files as they were."""
    import shutil
    import tempfile

    from hil.process.signals import deferred_signals

    if json_path.exists() and not json_path.is_file():  # a device: nothing to protect
        write(json_path)
        return
    json_path.parent.mkdir(parents=True, exist_ok=True)
    tmp: Path | None = None
    try:
        with deferred_signals():  # the directory and its name for the clean-up, together
            tmp = Path(tempfile.mkdtemp(dir=json_path.parent, prefix=f".{json_path.name}."))
        staged = tmp / json_path.name
        write(staged)
        Path(staged.with_suffix(".h")).replace(json_path.with_suffix(".h"))
        staged.replace(json_path)
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)


def run(args: argparse.Namespace) -> int:
    from firmware_model.errors import InputError
    from firmware_model.fuzzy_design import DEFAULT_DESIGN_PATH, load_design
    from firmware_model.fuzzy_tables import build_table, load_table, write_table
    from hil.outputs import OutputWriter, PathCheck

    paths = PathCheck().input("--design", args.design or DEFAULT_DESIGN_PATH)
    if args.verb == "build":
        out = Path(args.out)
        paths.output("--out", out, make_parents=True)  # as write_table: missing folders made
        paths.output("--out (its C header)", out.with_suffix(".h"), make_parents=True)
    else:
        paths.input("--table", args.table)
    paths.check()
    design = load_design(args.design)
    if args.verb == "build":
        table, figures = build_table(design)
        outputs = OutputWriter()
        with outputs.writing("--out", out):
            _write_pair(out, lambda path: write_table(table, figures, design.source, path))
        if outputs.failures:
            return outputs.report()
        print(f"wrote {out} and {out.with_suffix('.h')}")
        print(json.dumps({"crc32": f"0x{table.crc32:08X}", **figures}))
        return 0
    table = load_table(args.table, design.sha256())
    rebuilt, _ = build_table(design)
    if rebuilt != table:
        raise InputError(f"{args.table}: table differs from a fresh build of {design.source}")
    print(f"{args.table}: CRC 0x{table.crc32:08X} ok, matches {design.source}")
    return 0
