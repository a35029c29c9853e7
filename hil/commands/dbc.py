"""`emb-hil dbc report|check`: the bus contract, its bus load and its E2E coverage."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from firmware_model.com_contract import (
    CONTRACT_FRAMES,
    DEFAULT_DBC_PATH,
    check_e2e_lengths,
    load_contract,
    printable,
)
from firmware_model.e2e import undetected_corruptions
from firmware_model.errors import InputError
from hil.bus.load import LOAD_LIMIT, bus_load

NAME = "dbc"
HELP = "the CAN contract: per-frame bus load (worst-case stuffing) and E2E checks"
DESCRIPTION = (
    "report: per-frame bits, time on the bus and load of every cyclic frame of the DBC\n"
    "        at its baud rate with worst-case bit stuffing, and the total (limit 50 %).\n"
    "check:  load a DBC strictly and verify what the COM layer needs (one frame per\n"
    "        ID and per name, 11-bit IDs, signals inside the DLC and not overlapping,\n"
    "        E2E profile 2 CRC/counter layout and Data IDs, DLC = the declared E2E\n"
    "        length, cycle times in whole 1 ms task periods and multiples of the\n"
    "        ECU_VoltageCmd cycle, ranges), the five frames of the contract, and that\n"
    "        no 1- or 2-bit corruption of any frame passes the E2E CRC check.\n"
    "        Text from the file is printed escaped (no control characters)."
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="verb", metavar="{report,check}")
    sub.required = True
    report = sub.add_parser("report", help="bus load per frame and total")
    report.add_argument("--dbc", type=Path, default=DEFAULT_DBC_PATH, help="DBC file (default: dbc/emb.dbc)")
    report.add_argument("--json", type=Path, default=None, metavar="PATH", help="also write the figures as JSON")
    report.set_defaults(handler=_report)
    check = sub.add_parser("check", help="validate a DBC against the COM layer's needs")
    check.add_argument("file", type=Path, help="DBC file")
    check.set_defaults(handler=_check)


def run(args: argparse.Namespace) -> int:  # pragma: no cover - subparser handlers run
    return int(args.handler(args))


def _report(args: argparse.Namespace) -> int:
    from hil.outputs import OutputWriter, PathCheck

    PathCheck().input("--dbc", args.dbc).output("--json", args.json).check()
    contract = load_contract(args.dbc)
    load = bus_load(contract)
    print(f"{printable(contract.path)}: classic CAN {load.baudrate // 1000} kbit/s, 11-bit IDs, worst-case bit stuffing")
    print(f"{'ID':>6}  {'frame':<18} {'DLC':>3} {'cycle':>7} {'bits':>5} {'time':>8} {'load':>7}")
    for f in load.frames:
        print(
            f"{f.frame_id:#06x}  {printable(f.name):<18} {f.dlc:>3} {f.cycle_time_ms:>4} ms {f.bits_worst:>5}"
            f" {f.time_worst_us:>5.0f} us {100 * f.load_worst:>6.2f}%"
        )
    print(
        f"total worst case {100 * load.total_worst:.2f}% (without stuffing {100 * load.total_nominal:.2f}%),"
        f" limit {100 * LOAD_LIMIT:.0f}%: {'OK' if load.total_worst < LOAD_LIMIT else 'OVER LIMIT'}"
    )
    outputs = OutputWriter()
    outputs.text("--json", args.json, json.dumps(load.as_dict(), indent=2) + "\n")
    if outputs.report():
        return 1
    return 0 if load.total_worst < LOAD_LIMIT else 1


def _check(args: argparse.Namespace) -> int:
    """Load (every structural check of firmware_model.com_contract), the contract's
    frames, the declared E2E lengths, then the E2E 1/2-bit proof per frame."""
    from hil.outputs import PathCheck

    PathCheck().input("file", args.file).check()
    contract = load_contract(args.file)
    where = printable(contract.path)
    contract.require(CONTRACT_FRAMES)
    check_e2e_lengths(contract.path)
    for frame in contract.frames:
        missed = undetected_corruptions(frame.data_id_list, frame.dlc, max_weight=2)
        if missed:
            counter, bits = missed[0]
            raise InputError(
                f"{where}: {printable(frame.name)}: E2E_DataIDList lets {len(missed)} 1/2-bit"
                f" corruptions pass (e.g. counter {counter}, bits {bits})"
            )
    load = bus_load(contract)
    print(
        f"{where}: OK: {len(contract.frames)} frames, E2E P02 on all, no 1/2-bit corruption"
        f" undetected, bus load {100 * load.total_worst:.2f}% worst case"
    )
    return 0
