"""`emb-hil fuzzy build|check`: generate / verify the ECU's fuzzy lookup table."""

from __future__ import annotations

import argparse
import json

from firmware_model.errors import InputError
from firmware_model.fuzzy_design import load_design
from firmware_model.fuzzy_tables import DEFAULT_TABLE_PATH, build_table, load_table, write_table

NAME = "fuzzy"
HELP = "build the integer fuzzy lookup table (JSON + C header) from the design file, or check it"
DESCRIPTION = (
    "build: sample the float reference of the design (default\n"
    "firmware_model/fuzzy_design.toml) at power-of-two breakpoints, write the table as\n"
    "JSON (loaded by the ECU model, CRC-checked) and as a C header beside it.\n"
    "check: verify that a table's CRC is intact and that it matches the design."
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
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


def run(args: argparse.Namespace) -> int:
    design = load_design(args.design)
    if args.verb == "build":
        table, figures = build_table(design)
        json_path, header_path = write_table(table, figures, design.source, args.out)
        print(f"wrote {json_path} and {header_path}")
        print(json.dumps({"crc32": f"0x{table.crc32:08X}", **figures}))
        return 0
    table = load_table(args.table, design.sha256())
    rebuilt, _ = build_table(design)
    if rebuilt != table:
        raise InputError(f"{args.table}: table differs from a fresh build of {design.source}")
    print(f"{args.table}: CRC 0x{table.crc32:08X} ok, matches {design.source}")
    return 0
