"""Benchmark: the HIL loop over the default bus vs that bus's bare round trip (same run);
realtime ECU jitter and overruns.

Usage: python bench/bench_hil.py [--scenario NAME] [--duration S] [--realtime-duration S]
       [--pings N] [--rt-priority N] [--json PATH]
(the same measurement as `emb-hil bench hil`; see hil/benchmarks/hil.py).
"""

from __future__ import annotations

import argparse
import sys

from firmware_model.errors import InputError
from hil.benchmarks import hil


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=hil.HELP)
    hil.add_arguments(parser)
    try:
        return hil.run(parser.parse_args(argv))
    except InputError as err:
        print(f"bench_hil: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
