"""`emb-hil bench NAME`: run one benchmark (targets are the modules of bench)."""

from __future__ import annotations

import argparse

from hil.registry import add_subcommands

NAME = "bench"
HELP = "measure speed: real-time factors, speed-ups and per-step costs against a baseline"
DESCRIPTION = (
    "Run a benchmark. Each target measures its subject and a baseline in the same run\n"
    "and reports both absolute figures and their ratio (the machines are shared and noisy)."
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_subcommands(parser, "bench", "target")


def run(args: argparse.Namespace) -> int:
    raise AssertionError("unreachable: the target's own handler runs")  # pragma: no cover
