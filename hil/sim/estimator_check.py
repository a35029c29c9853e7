"""The clamp-force estimator's error against the true force, per scenario and plant.

    python -m hil.sim.estimator_check [--json PATH]

For every scenario (the five and the hard ones) and every plant variant
(:mod:`hil.sim.plants`), the one-process closed loop runs with the ECU's default
controller on the measured force, and the estimator
(:class:`firmware_model.force_estimator.ForceEstimator`) is fed what the ECU gets: at
every CORNER_MotorState cycle (the DBC's period) the spindle position quantised as the
corner packs it and the measured force of the same cycle. Two errors, over the
MotorState samples with a true force of at least ``MIN_FORCE_N``:

* **tracking**: the estimate at each sample from what was learned up to the previous
  one (a sensor lost now would leave this error for the first 10 ms), once the
  application has given a slope; before that (**unlearned**: the first samples of a
  rise) the estimate rests on the nominal calibration, and its error is that of the
  brake against the nominal one;
* **after loss**: learning stops at ``LOSS_FRACTION`` of the run (the sensor dies
  there) and the estimate follows the spindle alone to the end, while the brake goes
  on doing what the healthy loop did.

Both as the largest |estimate - true| / true, in per cent.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import asdict, dataclass

import numpy as np

from firmware_model.errors import InputError
from firmware_model.com_contract import CORNER_MOTOR_STATE, ECU_VOLTAGE_CMD, load_contract
from firmware_model.fixedpoint import saturate
from firmware_model.force_estimator import ForceEstimator
from plant.calibration import table_for_params
from plant.params import load_params
from hil.outputs import PathCheck, write_text
from hil.scenarios import ALL_SCENARIOS
from hil.sim.closed_loop import DEFAULT_RATE_HZ, DEFAULT_SIM_CONTROLLER, make_controller
from hil.sim.plants import PLANT_VARIANTS, run_on_plant

MIN_FORCE_N = 2000.0  # the goal's range: errors count from 2 kN on
LOSS_FRACTION = 0.6  # the sensor dies at this fraction of the run


@dataclass(frozen=True)
class EstimatorError:
    """Largest relative errors of one run, per cent (None: no sample >= MIN_FORCE_N)."""

    scenario: str
    plant: str
    samples: int
    tracking_pct: float | None
    unlearned_pct: float | None
    after_loss_pct: float | None
    loss_s: float


def motor_state_every_cycles() -> int:
    """ECU cycles per CORNER_MotorState frame (the DBC's cycle times)."""
    contract = load_contract()
    return contract.frame(CORNER_MOTOR_STATE).cycle_time_ms // contract.frame(ECU_VOLTAGE_CMD).cycle_time_ms


def check_run(scenario_name: str, plant_name: str) -> EstimatorError:
    """Run one scenario on one plant variant and measure the estimator's errors."""
    scenario = ALL_SCENARIOS[scenario_name]
    variant = PLANT_VARIANTS[plant_name]
    base = load_params()
    result = run_on_plant(scenario, make_controller(DEFAULT_SIM_CONTROLLER), variant, base,
                          rate_hz=DEFAULT_RATE_HZ)
    # the ECU's calibration is the nominal brake's: the variant is what it must learn
    table = table_for_params(None)
    scaling = load_contract().scaling(CORNER_MOTOR_STATE, "MotorState_SpindlePos")
    every = motor_state_every_cycles()
    n = len(result.request_raw)
    loss_cycle = int(LOSS_FRACTION * n)
    tracking = ForceEstimator(table)
    frozen = ForceEstimator(table)
    worst_track, worst_unlearned, worst_loss, samples = None, None, None, 0
    previous_request_raw = 0
    for k in range(0, n, every):
        spindle_raw = saturate(scaling.physical_to_raw(result.spindle_position_m[k] * 1e3),
                               scaling.valid_min, scaling.valid_max)
        force_raw = int(result.measured_force_raw[k])
        true_n = float(result.clamp_force_n[k])
        if true_n >= MIN_FORCE_N:
            samples += 1
            err = abs(tracking.estimate_raw(spindle_raw) - true_n) / true_n * 100.0
            if tracking.slope_learned:
                worst_track = err if worst_track is None else max(worst_track, err)
            else:
                worst_unlearned = err if worst_unlearned is None else max(worst_unlearned, err)
            if k >= loss_cycle:
                err = abs(frozen.estimate_raw(spindle_raw) - true_n) / true_n * 100.0
                worst_loss = err if worst_loss is None else max(worst_loss, err)
        request_raw = int(result.request_raw[k])
        if request_raw > 0 and previous_request_raw == 0:  # an application starts
            tracking.start_application()
            if k < loss_cycle:
                frozen.start_application()
        previous_request_raw = request_raw
        if request_raw == 0:
            continue
        tracking.learn(spindle_raw, force_raw)
        if k < loss_cycle:
            frozen.learn(spindle_raw, force_raw)
    return EstimatorError(scenario_name, plant_name, samples, worst_track, worst_unlearned, worst_loss,
                          loss_cycle / result.rate_hz)


def check_all(scenarios: list[str] | None = None, plants: list[str] | None = None) -> list[EstimatorError]:
    return [check_run(s, p) for s in (scenarios or list(ALL_SCENARIOS))
            for p in (plants or list(PLANT_VARIANTS))]


def _fmt(value: float | None) -> str:
    return "n/a" if value is None else f"{value:.2f}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m hil.sim.estimator_check", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--json", metavar="PATH", help="write the rows as JSON")
    args = parser.parse_args(argv)
    try:
        PathCheck().output("--json", args.json).check()  # before any run
    except InputError as err:
        print(f"{parser.prog}: error: {err}", file=sys.stderr)
        return 2
    rows = check_all()
    print(f"{'scenario':<11} {'plant':<14} {'samples':>7} {'tracking [%]':>12} "
          f"{'unlearned [%]':>13} {'after loss [%]':>14} {'loss at [s]':>11}")
    for r in rows:
        print(f"{r.scenario:<11} {r.plant:<14} {r.samples:>7} {_fmt(r.tracking_pct):>12} "
              f"{_fmt(r.unlearned_pct):>13} {_fmt(r.after_loss_pct):>14} {r.loss_s:>11.3f}")
    if args.json:
        write_text(args.json, json.dumps([asdict(r) for r in rows], indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
