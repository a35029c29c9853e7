"""The computation behind `emb-hil fixedpoint report` (imported when the report runs).

:func:`build_report` runs the closed loop of each scenario with the integer controller,
collects the observed ranges of every quantity of the controller path
(:func:`observed_quantities`) and the error of the integer map against the float
reference (:func:`error_analysis`); :func:`format_report` renders it as text.
"""

from __future__ import annotations

import argparse

import numpy as np

from firmware_model.fixedpoint import IntFormat
from firmware_model.fuzzy_design import load_design
from firmware_model.fuzzy_fixed import FixedFuzzyController, quantity_formats
from firmware_model.fuzzy_tables import reference_lsb
from firmware_model.scaling import CLAMP_FORCE, VOLTAGE
from hil.sim.closed_loop import ForceErrorCycle, run_closed_loop
from hil.scenarios import SCENARIOS, get_scenario
from plant.corner import BrakeCorner
from plant.physics import load_checked_params as load_params

#: (quantity, trace key, saturation flag key or None)
_TRACED = (
    ("force_error_raw", "force_error_raw", "input_saturated"),
    ("error_folded", "error_folded", None),
    ("table_index", "table_index", None),
    ("interp_frac", "interp_frac", None),
    ("table_entry", "table_entry", None),
    ("interp_acc", "interp_acc", None),
    ("voltage_raw", "voltage_raw", "output_saturated"),
)


def _row(fmt: IntFormat, values: list[int], saturations: int) -> dict[str, object]:
    lo, hi = (min(values), max(values)) if values else (0, 0)
    return {
        **fmt.describe(),
        "observed_min_raw": lo,
        "observed_max_raw": hi,
        "observed_min_physical": lo * fmt.lsb,
        "observed_max_physical": hi * fmt.lsb,
        "headroom_bits": fmt.headroom_bits(max(abs(lo), abs(hi))),
        "saturation_count": saturations,
        "overflow_count": sum(1 for v in values if not fmt.fits(v)),
        "samples": len(values),
    }


def observed_quantities(controller: FixedFuzzyController, runs: list) -> dict[str, dict]:
    """Observed ranges of the bus signals and the controller intermediates over ``runs``."""
    formats = quantity_formats(controller.table)
    bus_request = IntFormat("request_raw (VCU_BrakeRequest)", 16, False, 0, CLAMP_FORCE.lsb, "N")
    bus_force = IntFormat("measured_force_raw (CORNER_ClampForce)", 16, False, 0, CLAMP_FORCE.lsb, "N")
    requests = [int(v) for r in runs for v in r.request_raw]
    forces = [int(v) for r in runs for v in r.measured_force_raw]
    req_sat = sum(int(np.sum((r.command_n < CLAMP_FORCE.raw_min - 0.5)
                             | (r.command_n >= CLAMP_FORCE.raw_max + 0.5))) for r in runs)
    force_sat = sum(int(np.sum(r.clamp_force_n >= CLAMP_FORCE.raw_max + 0.5)) for r in runs)
    rows = {"request_raw": _row(bus_request, requests, req_sat),
            "measured_force_raw": _row(bus_force, forces, force_sat)}
    traces = [controller.trace(int(e)) for r in runs for e in r.force_error_raw]
    raw_errors = [int(e) for r in runs for e in r.force_error_raw]
    for name, key, flag in _TRACED:
        values = [t[key] for t in traces]
        saturations = sum(t[flag] for t in traces) if flag else 0
        row = _row(formats[name], values, saturations)
        if name == "force_error_raw":  # before saturation to the universe (int32 held)
            row["observed_min_raw_before_saturation"] = min(raw_errors)
            row["observed_max_raw_before_saturation"] = max(raw_errors)
            row["saturated_to"] = [controller.table.input_min_raw, controller.table.input_max_raw]
        rows[name] = row
    return rows


def error_analysis(controller: FixedFuzzyController, design) -> dict[str, object]:
    """Integer map vs the float reference over every raw input of the universe, in LSB."""
    table = controller.table
    lo = table.origin_raw
    hi = table.input_max_raw
    exact = reference_lsb(design, lo, hi)
    offsets = np.arange(hi - lo + 1)
    bp = np.array(table.breakpoint_offsets())
    linear = np.interp(offsets, bp, exact[np.minimum(bp, hi - lo)])
    integer = np.array([controller.step(lo + int(o)) for o in offsets])
    interp = linear - exact
    rounding = integer - linear
    total = integer - exact

    def stats(err: np.ndarray) -> dict[str, float]:
        m, rms = float(np.max(np.abs(err))), float(np.sqrt(np.mean(err**2)))
        return {"max_abs_lsb": m, "rms_lsb": rms, "max_abs_v": m * VOLTAGE.lsb,
                "rms_v": rms * VOLTAGE.lsb}

    return {
        "inputs": [lo, hi] if not table.fold_odd else [-hi, hi],
        "inputs_evaluated": len(offsets),
        "note": "odd table: the negative half is the exact mirror" if table.fold_odd else "",
        "total": stats(total),
        "interpolation": stats(interp),
        "rounding": stats(rounding),
        "table_entries": len(table.values),
        "table_bytes": table.size_bytes,
        "table_crc32": f"0x{table.crc32:08X}",
    }


def build_report(args: argparse.Namespace) -> dict[str, object]:
    design = load_design(args.design)
    controller = FixedFuzzyController.load(args.table, design_path=args.design) \
        if (args.table or args.design) else FixedFuzzyController.load()
    corner = BrakeCorner(load_params(args.params))
    names = [args.scenario] if args.scenario else list(SCENARIOS)
    runs = [run_closed_loop(get_scenario(n), ForceErrorCycle(controller), corner,
                            controller_name="fuzzy-fixed") for n in names]
    return {
        "scenarios": names,
        "cycles": sum(len(r.voltage_raw) for r in runs),
        "rounding": "half away from zero",
        "overflow": "saturate",
        "quantities": observed_quantities(controller, runs),
        "error_vs_float_reference": error_analysis(controller, design),
    }


def format_report(report: dict) -> str:
    lines = [f"fixed-point report: {report['cycles']} closed-loop cycles over "
             f"{', '.join(report['scenarios'])}; rounding {report['rounding']}, "
             f"overflow: {report['overflow']}",
             f"{'quantity':<20}{'Q format':>10}{'type':>9}{'LSB':>13}{'representable':>26}"
             f"{'observed min..max':>26}{'headroom':>9}{'sat.':>6}{'ovf.':>5}"]
    for name, q in report["quantities"].items():
        lsb = f"{q['lsb']:.4g} {q['unit']}"
        rep = f"{q['min_raw']}..{q['max_raw']}"
        obs = f"{q['observed_min_raw']}..{q['observed_max_raw']}"
        lines.append(f"{name:<20}{q['q_format']:>10}{q['c_type']:>9}{lsb:>13}{rep:>26}{obs:>26}"
                     f"{q['headroom_bits']:>9}{q['saturation_count']:>6}{q['overflow_count']:>5}")
    fe = report["quantities"]["force_error_raw"]
    lines.append(f"force_error_raw before saturation to the universe {fe['saturated_to']}: "
                 f"{fe['observed_min_raw_before_saturation']}..{fe['observed_max_raw_before_saturation']} N "
                 f"({fe['saturation_count']} of {fe['samples']} cycles saturated)")
    e = report["error_vs_float_reference"]
    lines.append(f"error vs float reference over all {e['inputs_evaluated']} raw inputs "
                 f"{e['inputs'][0]}..{e['inputs'][1]} N ({e['note'] or 'full table'}):")
    for part in ("total", "interpolation", "rounding"):
        s = e[part]
        lines.append(f"  {part:<14} max {s['max_abs_lsb']:.4f} LSB ({1000 * s['max_abs_v']:.3f} mV)"
                     f"   RMS {s['rms_lsb']:.4f} LSB ({1000 * s['rms_v']:.3f} mV)")
    lines.append(f"table: {e['table_entries']} int32 entries = {e['table_bytes']} bytes, "
                 f"CRC-32 {e['table_crc32']}")
    return "\n".join(lines)
