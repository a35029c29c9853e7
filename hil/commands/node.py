"""`emb-hil node plant|ecu|vcu`: one node of the HIL loop alone on a bus."""

from __future__ import annotations

import argparse
import sys

NAME = "node"
HELP = "run one node (plant, ecu or vcu) alone on a CAN bus, e.g. against real hardware"
DESCRIPTION = """\
Run one node of the loop by itself, so that a real ECU or a real brake corner can
take the other side of the bus:

  plant  the brake corner: answers each ECU_VoltageCmd (lockstep) or runs its own
         1 ms clock (realtime), sends CORNER_ClampForce / CORNER_MotorState
  ecu    EcuTask with the fixed-point fuzzy controller: a cycle when its inputs are
         complete (lockstep) or every 1 ms (realtime)
  vcu    plays --scenario as VCU_BrakeRequest every 10 ms

The bus flags are those of `emb-hil run`; the default bus here is emb-mesh and needs
--channel DIR, the directory the other nodes and tools use
(python -m can.logger -i emb-mesh -c DIR records it); or --channel
ws://127.0.0.1:PORT/ of a running python-can-remote server (python -m can_remote
--interface=virtual -H 127.0.0.1 -p PORT), --bus socketcan --channel vcan0, or
python-can's configuration. Stops on Ctrl-C or SIGTERM (exit code 130 / 143),
after --max-wall seconds, or when its part is done (plant/vcu: the scenario). Every
input and output (--stats) is checked before the node is built (exit code 2).
"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from hil.nodes.main import add_arguments as add_node_process_arguments

    add_node_process_arguments(parser)
    parser.set_defaults(exit_when_finished=True)
    parser.add_argument("--keep-running", dest="exit_when_finished", action="store_false",
                        help="do not exit when the node's part of the scenario is done")


def run(args: argparse.Namespace) -> int:
    import json
    import signal
    import threading

    from hil.nodes.factory import options_from_args
    from hil.nodes.main import run_node

    stop = threading.Event()
    received: list[int] = []

    def on_signal(signum: int, _frame: object) -> None:
        received.append(signum)
        stop.set()

    options = options_from_args(args)
    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        code = run_node(args.role, options, args, stop)
    finally:
        for s, h in previous.items():
            signal.signal(s, h)
    if args.stats is not None and args.stats.is_file():
        try:
            sent = json.loads(args.stats.read_text()).get("sent", {})
            print(f"emb-hil node {args.role}: frames sent {sent}", file=sys.stderr)
        except (OSError, ValueError):
            pass  # run_node said why the file is not there
    if received:
        print(f"emb-hil node {args.role}: stopped by {signal.Signals(received[0]).name}",
              file=sys.stderr)
        return 128 + received[0]
    return code
