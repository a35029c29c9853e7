"""`emb-hil sim`: the closed loop in one process (scenario, controller, plant)."""

from __future__ import annotations

import argparse
import json
import sys

NAME = "sim"
HELP = "run a scenario in the one-process closed loop (fuzzy controller + plant), report metrics"


def _description() -> str:
    from hil.scenarios import ALL_SCENARIOS
    from hil.sim.closed_loop import CONTROLLERS
    from hil.sim.plants import PLANT_VARIANTS

    return (
        "Closed loop without a bus: every controller cycle (1 ms at 1000 Hz) the measured\n"
        "clamp force is quantised as its CAN signal (1 N), the VCU request is the scenario's\n"
        "command sampled every 10 ms (1 N), the controller maps the raw force error to the\n"
        "raw voltage (0.01 V) and the plant integrates with that voltage held.\n"
        f"Scenarios: {', '.join(ALL_SCENARIOS)}. Controllers: {', '.join(CONTROLLERS)}.\n"
        f"Plants (--plant, hil/sim/plants.py): {', '.join(PLANT_VARIANTS)}; the metrics use the\n"
        "true clamp force also when the sensor is noisy.\n"
        "Prints the metrics (hil/sim/metrics.py) as JSON; --json also stores the trajectory,\n"
        "--plot draws the paper's Figs. 7-9 (force, spindle position, motor speed) + voltage.\n"
        "Files are checked before the run (exit 2); an output that cannot be written is one\n"
        "line and exit code 1, the others are still written."
    )


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from hil.scenarios import ALL_SCENARIOS
    from hil.sim.closed_loop import CONTROLLERS, DEFAULT_RATE_HZ, DEFAULT_SIM_CONTROLLER
    from hil.sim.plants import NOMINAL, PLANT_VARIANTS

    parser.description = _description()
    parser.add_argument("--scenario", default="paper-fig7", choices=list(ALL_SCENARIOS),
                        help="command scenario (default: paper-fig7)")
    parser.add_argument("--plant", default=NOMINAL, choices=list(PLANT_VARIANTS),
                        help="plant variant applied to --params (default: nominal)")
    parser.add_argument("--controller", default=DEFAULT_SIM_CONTROLLER, choices=list(CONTROLLERS),
                        help=f"per-cycle controller (default: {DEFAULT_SIM_CONTROLLER}, the ECU's "
                        "default integer controller; fuzzy-fixed is the paper's law; "
                        "ecu = the full ECU task with COM, E2E and state machine)")
    parser.add_argument("--rate-hz", type=int, default=DEFAULT_RATE_HZ,
                        help="controller rate, a multiple of 100 Hz (default: 1000)")
    parser.add_argument("--params", metavar="FILE", help="plant parameter TOML (default: packaged)")
    parser.add_argument("--json", metavar="PATH", help="write metrics and trajectory as JSON")
    parser.add_argument("--plot", metavar="PATH", help="write the report plot (.png, .pdf, .svg, ...)")


def run(args: argparse.Namespace) -> int:
    from hil.commands._progress import Progress
    from hil.outputs import PLOT, OutputWriter, PathCheck
    from hil.scenarios import get_scenario
    from hil.sim.closed_loop import make_controller, vcu_every_cycles, write_trajectory_json
    from hil.sim.metrics import tracking_metrics
    from hil.sim.plants import get_variant, run_on_plant
    from plant._numba_cache import COMPILE_NOTICE
    from plant.integrator import compiled_code_cached
    from plant.physics import load_checked_params as load_params

    PathCheck().input("--params", args.params).output("--json", args.json) \
        .output("--plot", args.plot, PLOT).check()
    vcu_every_cycles(args.rate_hz)  # InputError before the run
    scenario = get_scenario(args.scenario)
    variant = get_variant(args.plant)
    base = load_params(args.params)
    variant.check(base)
    if not compiled_code_cached():
        print(COMPILE_NOTICE, file=sys.stderr, flush=True)
    controller = make_controller(args.controller, args.params)
    with Progress(f"sim {scenario.name}", unit="cycles") as progress:
        result = run_on_plant(scenario, controller, variant, base, rate_hz=args.rate_hz,
                              controller_name=args.controller, progress=progress.update)
    metrics = tracking_metrics(result.t_s, result.command_n, result.clamp_force_n,
                               result.voltage_v, scenario.settle_from_s)
    print(json.dumps({"scenario": scenario.name, "controller": args.controller,
                      "plant": variant.name, "rate_hz": args.rate_hz, **metrics}))
    outputs = OutputWriter()
    outputs.file("--json", args.json, lambda tmp: write_trajectory_json(result, metrics, tmp))
    if args.plot:
        from hil.plots.closed_loop import plot_closed_loop

        outputs.file("--plot", args.plot, lambda tmp: plot_closed_loop(result, tmp, metrics))
    return outputs.report()
