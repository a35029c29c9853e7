"""Benchmark: us per fuzzy controller step, integer path vs float reference (same run).

Usage: python bench/bench_controller.py [--rounds N] [--inputs N] [--json PATH]
(the same measurement as `emb-hil bench controller`; see hil/benchmarks/controller.py).
"""

from __future__ import annotations

import argparse
import sys

from hil.benchmarks import controller


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=controller.HELP)
    controller.add_arguments(parser)
    return controller.run(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
