"""`emb-hil bench controller`: microseconds per fuzzy controller step, integer vs float.

Both controllers run in the same process on the same input sequence (every raw force
error of the universe and beyond, shuffled with a fixed seed so branch patterns are not
trivially predictable), interleaved over several rounds; the median per round is
reported, with the float reference as the baseline (speed-up = float / integer). The
integer figure is the real per-cycle ``FixedFuzzyController.step``; goal <= 5 us.
"""

from __future__ import annotations

import argparse
import json
import random
import statistics
import time
from collections.abc import Callable
from pathlib import Path

from firmware_model.fuzzy_design import load_design
from firmware_model.fuzzy_fixed import FixedFuzzyController
from firmware_model.fuzzy_float import FloatFuzzyController

NAME = "controller"
HELP = "us per controller step: integer fuzzy step vs the float reference (same run)"
GOAL_US = 5.0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--rounds", type=int, default=7, help="interleaved rounds (default 7)")
    parser.add_argument("--inputs", type=int, default=5000,
                        help="inputs per round for the integer step (default 5000; the float "
                        "reference gets a tenth: it is far slower, the reported speed-up says "
                        "how much)")
    parser.add_argument("--json", metavar="PATH", help="write the figures as JSON")


def _us_per_call(fn: Callable[[int], object], inputs: list[int]) -> float:
    start = time.perf_counter()
    for e in inputs:
        fn(e)
    return (time.perf_counter() - start) / len(inputs) * 1e6


def measure(rounds: int = 7, n_inputs: int = 5000) -> dict[str, object]:
    """Median us per step of both controllers over ``rounds`` interleaved rounds."""
    if rounds < 1 or n_inputs < 10:
        from firmware_model.errors import InputError

        raise InputError("--rounds must be >= 1 and --inputs >= 10")
    fixed = FixedFuzzyController.load()
    ref = FloatFuzzyController(load_design())
    hi = fixed.table.input_max_raw
    rng = random.Random(1234)
    inputs = [rng.randint(-hi - 1000, hi + 1000) for _ in range(n_inputs)]
    float_inputs = inputs[: max(10, n_inputs // 10)]
    fixed_us, float_us = [], []
    for _ in range(rounds):
        fixed_us.append(_us_per_call(fixed.step, inputs))
        float_us.append(_us_per_call(ref.step, float_inputs))
    integer, reference = statistics.median(fixed_us), statistics.median(float_us)
    return {
        "integer_step_us": integer,
        "integer_step_us_min": min(fixed_us),
        "float_reference_us": reference,
        "float_reference_us_min": min(float_us),
        "speedup_float_over_integer": reference / integer,
        "goal_integer_us": GOAL_US,
        "goal_met": integer <= GOAL_US,
        "rounds": rounds,
        "inputs_per_round": {"integer": len(inputs), "float": len(float_inputs)},
    }


def run(args: argparse.Namespace) -> int:
    figures = measure(args.rounds, args.inputs)
    print(f"integer fuzzy step : {figures['integer_step_us']:.3f} us/step (median of "
          f"{args.rounds}; best {figures['integer_step_us_min']:.3f}); goal <= {GOAL_US} us: "
          f"{'met' if figures['goal_met'] else 'NOT met'}")
    print(f"float reference    : {figures['float_reference_us']:.1f} us/step (best "
          f"{figures['float_reference_us_min']:.1f})")
    print(f"speed-up           : {figures['speedup_float_over_integer']:.0f}x (float / integer, same run)")
    if args.json:
        Path(args.json).write_text(json.dumps(figures, indent=1) + "\n", encoding="utf-8")
    return 0
