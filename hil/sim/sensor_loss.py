"""The force sensor dies while braking: what the full ECU does with each brake.

    python -m hil.sim.sensor_loss [--scenario hold] [--loss-s 0.4] [--json PATH]

The one-process closed loop with the full ECU task (COM, E2E, state machine, the
default controller: :class:`hil.sim.loop_adapter.FullEcuCycle`) on every plant variant
of :mod:`hil.sim.plants`, calibrated to that brake as it left the line
(:func:`plant.calibration.table_for_plant`: the stiffness curve of its parameters,
without the drift a hot pad adds later). From ``--loss-s`` on no CORNER_ClampForce
frame reaches the ECU. Per variant: the ECU's state at the end, the cycle it started
braking on the estimated force, and the largest deviation of the true clamp force from
the request over the rest of the run (per cent of the request; the goal: within 10 %).
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import asdict, dataclass

import numpy as np

from firmware_model.com_contract import CORNER_CLAMP_FORCE, EcuState, load_contract
from firmware_model.controllers import make_ecu_controller
from firmware_model.ecu import EcuTask
from firmware_model.errors import InputError
from firmware_model.frames import CanFrame
from plant.calibration import table_for_plant
from plant.params import load_params
from hil.outputs import PathCheck, check_number, write_text
from hil.scenarios import ALL_SCENARIOS
from hil.sim.closed_loop import DEFAULT_RATE_HZ
from hil.sim.loop_adapter import FullEcuCycle
from hil.sim.plants import PLANT_VARIANTS, run_on_plant

DEFAULT_SCENARIO = "hold"  # 10 kN from 0.05 s to 1.5 s
DEFAULT_LOSS_S = 0.4


class SensorLossCycle(FullEcuCycle):
    """FullEcuCycle whose ECU gets no CORNER_ClampForce from cycle ``loss_cycle`` on;
    records the ECU state of every cycle."""

    def __init__(self, task: EcuTask, loss_cycle: int) -> None:
        super().__init__(task)
        self.loss_cycle = loss_cycle
        self._force_id = load_contract().frame(CORNER_CLAMP_FORCE).frame_id
        self.states: list[int] = []

    def sensor_frames(self, k: int, frames: list[CanFrame]) -> list[CanFrame]:
        self.states.append(int(self.task.state))  # the state the previous cycle left
        if k < self.loss_cycle:
            return frames
        return [f for f in frames if f.arbitration_id != self._force_id]


@dataclass(frozen=True)
class SensorLossResult:
    """One run: states and the force kept after the loss."""

    scenario: str
    plant: str
    loss_s: float
    estimated_from_s: float | None  # first cycle DEGRADED on the estimate (None: never)
    fault_at_s: float | None  # first FAULT after the loss (None: never)
    final_state: str
    max_deviation_pct: float  # max |true force - request| / request after the loss + 50 ms


def run_sensor_loss(plant: str, scenario: str = DEFAULT_SCENARIO,
                    loss_s: float = DEFAULT_LOSS_S) -> SensorLossResult:
    """Lose the force sensor at ``loss_s`` of ``scenario`` on the variant ``plant``."""
    variant = PLANT_VARIANTS[plant]
    base = load_params()
    task = EcuTask(make_ecu_controller(), stiffness=table_for_plant(variant.params(base)))
    loss_cycle = int(round(loss_s * DEFAULT_RATE_HZ))
    adapter = SensorLossCycle(task, loss_cycle)
    result = run_on_plant(ALL_SCENARIOS[scenario], adapter, variant, base, rate_hz=DEFAULT_RATE_HZ)
    states = np.array(adapter.states[1:] + [int(task.state)])  # the state of each cycle
    after = np.arange(len(states)) >= loss_cycle
    estimated = np.flatnonzero(after & (states == EcuState.DEGRADED))
    fault = np.flatnonzero(after & (states == EcuState.FAULT))
    settle = loss_cycle + DEFAULT_RATE_HZ // 20  # from 50 ms after the loss
    request = result.request_raw[settle:].astype(float)
    force = result.clamp_force_n[settle:len(result.request_raw)]
    held = request > 0
    deviation = np.abs(force[held] - request[held]) / request[held] * 100.0 if held.any() else np.zeros(1)
    return SensorLossResult(
        scenario=scenario, plant=plant, loss_s=loss_s,
        estimated_from_s=float(estimated[0]) / DEFAULT_RATE_HZ if estimated.size else None,
        fault_at_s=float(fault[0]) / DEFAULT_RATE_HZ if fault.size else None,
        final_state=EcuState(int(task.state)).name,
        max_deviation_pct=float(np.max(deviation)),
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m hil.sim.sensor_loss", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenario", default=DEFAULT_SCENARIO, choices=list(ALL_SCENARIOS))
    parser.add_argument("--loss-s", type=float, default=DEFAULT_LOSS_S, help="sensor lost at (s)")
    parser.add_argument("--json", metavar="PATH", help="write the rows as JSON")
    args = parser.parse_args(argv)
    try:
        duration_s = ALL_SCENARIOS[args.scenario].duration_s
        check_number("--loss-s", args.loss_s, 0.0, duration_s, lo_open=True, hi_open=True, unit="s")
        PathCheck().output("--json", args.json).check()
    except InputError as err:
        print(f"{parser.prog}: error: {err}", file=sys.stderr)
        return 2
    rows = [run_sensor_loss(plant, args.scenario, args.loss_s) for plant in PLANT_VARIANTS]
    print(f"{'plant':<14} {'estimated from [s]':>18} {'FAULT at [s]':>12} {'final':>9} "
          f"{'max |F - request| [%]':>21}")
    for r in rows:
        print(f"{r.plant:<14} {r.estimated_from_s if r.estimated_from_s is not None else '-':>18} "
              f"{r.fault_at_s if r.fault_at_s is not None else '-':>12} {r.final_state:>9} "
              f"{r.max_deviation_pct:>21.2f}")
    if args.json:
        write_text(args.json, json.dumps([asdict(r) for r in rows], indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
