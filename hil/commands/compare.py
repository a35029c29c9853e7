"""`emb-hil compare`: controllers x scenarios x plants against the full-voltage bound."""

from __future__ import annotations

import argparse
import json
import sys

NAME = "compare"
HELP = "compare controllers on scenarios and plant variants against the IAE lower bound"
DESCRIPTION = (
    "Run every controller on every scenario (and plant variant) in the one-process closed\n"
    "loop (as `emb-hil sim`) and print one table: IAE, the scenario's IAE lower bound and\n"
    "IAE / bound, overshoot, rise time (10-90 %), settling time (2 %), steady-state error\n"
    "(mean over the last 10 % of the run) and the voltage ripple at hold (peak to peak\n"
    "over the final 100 ms of every constant command > 0, the largest), then the bound\n"
    "per scenario. The bound (hil/sim/bound.py) is the plant's full-voltage response with\n"
    "ideal holding at the paper's 20 V (or a lower supply); its assumptions are printed.\n"
    "Defaults: every registered controller except the full-ECU tasks (ecu, ecu-*: they\n"
    "reproduce their controller's voltages), the five scenarios, the nominal plant.\n"
    "Hard cases: --scenarios hold,abs-8hz and --plants stiffness-30,...,hot-pad.\n"
    "--json and --markdown write the tables; --plot-dir writes force_<scenario>[@<plant>].png\n"
    "per scenario and iae_ratio.png (created if missing). Inputs and outputs are checked\n"
    "before any run (exit 2)."
)


def _names(flag: str, text: str | None, known: dict, default: list[str]) -> list[str]:
    """The comma-separated names of ``flag`` (``default`` when not given); InputError
    for an empty, repeated or unknown name (listing the known ones)."""
    from firmware_model.errors import InputError

    if text is None:
        return default
    names = [n.strip() for n in text.split(",")]
    for name in names:
        if not name:
            raise InputError(f"{flag} {text!r}: empty name in the list")
        if name not in known:
            raise InputError(f"{flag}: {name!r} is unknown (known: {', '.join(known)})")
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:
        raise InputError(f"{flag}: {', '.join(repeated)} listed twice")
    return names


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--controllers", metavar="A,B,..",
                        help="controllers (default: all except the full-ECU tasks)")
    parser.add_argument("--scenarios", metavar="X,Y,..", help="scenarios (default: the five)")
    parser.add_argument("--plants", metavar="P,Q,..", help="plant variants (default: nominal)")
    parser.add_argument("--params", metavar="FILE",
                        help="base plant parameter TOML the variants perturb (default: packaged)")
    parser.add_argument("--json", metavar="PATH", help="write the rows and bounds as JSON")
    parser.add_argument("--markdown", metavar="PATH", help="write the tables as markdown")
    parser.add_argument("--plot-dir", metavar="DIR", help="write the PNGs into DIR")


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from hil.commands._progress import Progress
    from hil.outputs import PLOT, OutputWriter, PathCheck
    from hil.scenarios import ALL_SCENARIOS
    from hil.sim.closed_loop import CONTROLLERS, DEFAULT_RATE_HZ
    from hil.sim.comparison import (compare, default_controllers, default_scenarios, to_json,
                                    to_markdown, to_text)
    from hil.sim.plants import NOMINAL, PLANT_VARIANTS
    from plant._numba_cache import COMPILE_NOTICE
    from plant.integrator import compiled_code_cached
    from plant.physics import load_checked_params

    controllers = _names("--controllers", args.controllers, CONTROLLERS, default_controllers())
    scenarios = _names("--scenarios", args.scenarios, ALL_SCENARIOS, default_scenarios())
    plants = _names("--plants", args.plants, PLANT_VARIANTS, [NOMINAL])
    from hil.plots.compare import IAE_RATIO_FILE, overlay_file_name

    plot_files: list[tuple[str, str, Path]] = []
    if args.plot_dir is not None:
        directory = Path(args.plot_dir)
        plot_files = [(s, p, directory / overlay_file_name(s, p)) for p in plants for s in scenarios]
    check = PathCheck().input("--params", args.params).output("--json", args.json) \
        .output("--markdown", args.markdown)
    for _, _, path in plot_files:
        check.output("--plot-dir", path, PLOT, make_parents=True)
    if args.plot_dir is not None:
        check.output("--plot-dir", Path(args.plot_dir) / IAE_RATIO_FILE, PLOT, make_parents=True)
    check.check()
    base = load_checked_params(args.params)
    if not compiled_code_cached():
        print(COMPILE_NOTICE, file=sys.stderr, flush=True)
    with Progress("compare", unit="runs") as progress:
        result = compare(controllers, scenarios, plants, base=base, params_path=args.params,
                         rate_hz=DEFAULT_RATE_HZ, progress=progress.update)
    print(to_text(result), end="")
    outputs = OutputWriter()
    outputs.text("--json", args.json, json.dumps(to_json(result), indent=1, allow_nan=False) + "\n")
    outputs.text("--markdown", args.markdown, to_markdown(result))
    if args.plot_dir is not None:
        from hil.plots.compare import plot_force_overlay, plot_iae_ratio

        with outputs.writing("--plot-dir", args.plot_dir):
            Path(args.plot_dir).mkdir(parents=True, exist_ok=True)
        for scenario, plant, path in plot_files:
            runs = [result.runs[(c, scenario, plant)] for c in controllers]
            bound = result.bounds[(scenario, plant)]
            outputs.file("--plot-dir", path,
                         lambda tmp, b=bound, r=runs, p=plant: plot_force_overlay(b, r, p, tmp))
        outputs.file("--plot-dir", Path(args.plot_dir) / IAE_RATIO_FILE,
                     lambda tmp: plot_iae_ratio(result.rows, tmp))
    return outputs.report()
