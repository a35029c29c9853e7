"""`emb-hil openloop`: run the brake corner open loop on a named voltage profile."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

NAME = "openloop"
HELP = "run the plant open loop on a voltage profile (paper Fig. 4): events, JSON, PNG"
MAX_DT_S = 1e-3  # the RK4 step must resolve the 1 ms control period


def _description() -> str:
    from plant.openloop import PROFILES

    return (
        "Integrate the full nonlinear EMB corner model (compiled fixed-step RK4) from rest\n"
        "on a named voltage profile and report the gap events (pad reaches / leaves the\n"
        "disc, interpolated between steps), spindle positions, the peak clamp force and\n"
        "the real-time factor of the integration.\n\nprofiles:\n"
        + "\n".join(f"  {p.name:14s} {p.description}" for p in PROFILES.values())
    )


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from hil.outputs import number
    from plant.openloop import PROFILES

    parser.description = _description()
    parser.add_argument("--profile", default="paper-fig4", choices=sorted(PROFILES),
                        help="voltage profile (default: paper-fig4)")
    parser.add_argument("--params", metavar="FILE",
                        help="plant parameter TOML (default: plant/data/emb_default.toml)")
    parser.add_argument("--dt", **number(0.0, MAX_DT_S, lo_open=True, hi_open=True, unit="s"),
                        metavar="S", dest="dt_s",
                        help="RK4 step in s (default: derived from the fastest mode)")
    parser.add_argument("--json", metavar="PATH", help="write the figures as JSON")
    parser.add_argument("--plot", metavar="PATH",
                        help="write the Fig. 4 panels (.png, .pdf, .svg, ...)")


def run(args: argparse.Namespace) -> int:
    from hil.outputs import PLOT, OutputWriter, PathCheck, check_number
    from plant.openloop import PROFILES, run_profile
    from plant.params import DEFAULT_PARAMS_PATH
    from plant.physics import load_checked_params as load_params

    PathCheck().input("--params", args.params or DEFAULT_PARAMS_PATH) \
        .output("--json", args.json).output("--plot", args.plot, PLOT).check()
    if args.dt_s is not None:
        check_number("--dt", args.dt_s, 0.0, MAX_DT_S, lo_open=True, hi_open=True, unit="s")
    params = load_params(args.params)
    from plant._numba_cache import COMPILE_NOTICE
    from plant.integrator import compiled_code_cached

    if not compiled_code_cached(recording=True):
        print(COMPILE_NOTICE, file=sys.stderr, flush=True)
    result = run_profile(params, PROFILES[args.profile], args.dt_s)
    summary = result.summary()
    summary["params_file"] = str(Path(args.params).resolve() if args.params
                                 else DEFAULT_PARAMS_PATH)
    fmt = lambda v: "none" if v is None else f"{v:.4f} s"  # noqa: E731
    print(f"profile {result.profile.name}: {result.profile.description}")
    print(f"  gap closed     {fmt(summary['gap_closed_s'])}")
    print(f"  gap reopened   {fmt(summary['gap_reopened_s'])}")
    print(f"  peak clamp     {summary['peak_clamp_force_n']:.0f} N at "
          f"{summary['peak_clamp_force_time_s']:.4f} s")
    print(f"  final spindle  {summary['final_spindle_m']:.4e} m "
          f"(start {summary['start_spindle_m']:.1e} m)")
    print(f"  integration    {summary['sim_s']:.3f} s simulated in {summary['wall_s']:.4f} s "
          f"wall (real-time factor {summary['realtime_factor']:.0f}), dt = "
          f"{summary['dt_s']:.3e} s, {summary['steps']} steps")
    outputs = OutputWriter()
    if outputs.text("--json", args.json, json.dumps(summary, indent=2) + "\n"):
        print(f"  wrote {args.json}")
    if args.plot:
        from hil.plots.open_loop import plot_openloop

        label = args.params or "plant/data/emb_default.toml"
        if outputs.file("--plot", args.plot, lambda tmp: plot_openloop(
                result, tmp, params_label=label, gap_m=params.pad_gap_m)):
            print(f"  wrote {args.plot}")
    return outputs.report()
