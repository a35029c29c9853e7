"""`emb-hil fixedpoint report`: widths, observed ranges and errors of the integer ECU path."""

from __future__ import annotations

import argparse
import json

NAME = "fixedpoint"
HELP = "fixed-point report of the integer fuzzy controller (formats, ranges, headroom, errors)"
DESCRIPTION = (
    "report: per quantity of the ECU's integer controller path its Q format, LSB,\n"
    "representable range, the min / max observed over closed-loop runs (all scenarios by\n"
    "default), headroom bits, saturation and overflow counts; then the error of the\n"
    "integer map against the float reference over every raw input, split into the\n"
    "interpolation error (linear interpolation of exact breakpoint values) and the\n"
    "rounding error (table entries to 2^-F LSB and the result to 1 LSB)."
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from hil.scenarios import SCENARIOS

    sub = parser.add_subparsers(dest="verb", metavar="{report}")
    sub.required = True
    report = sub.add_parser("report", help="print the report (and write it as JSON)",
                            description=DESCRIPTION,
                            formatter_class=argparse.RawDescriptionHelpFormatter)
    report.add_argument("--scenario", choices=list(SCENARIOS),
                        help="closed-loop run for the observed ranges (default: all scenarios)")
    report.add_argument("--table", metavar="PATH", help="table JSON (default: packaged)")
    report.add_argument("--design", metavar="FILE", help="design TOML (default: packaged)")
    report.add_argument("--params", metavar="FILE", help="plant parameter TOML (default: packaged)")
    report.add_argument("--json", metavar="PATH", help="write the report as JSON")


def run(args: argparse.Namespace) -> int:
    from hil.commands._fixedpoint_report import build_report, format_report
    from hil.outputs import OutputWriter, PathCheck

    PathCheck().input("--table", args.table).input("--design", args.design) \
        .input("--params", args.params).output("--json", args.json).check()
    report = build_report(args)
    print(format_report(report))
    outputs = OutputWriter()
    outputs.text("--json", args.json, json.dumps(report, indent=1, allow_nan=False) + "\n")
    return outputs.report()
