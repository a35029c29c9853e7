"""The control metrics of an `emb-hil run` summary, against the one-process closed loop.

:func:`run_metrics` computes the metrics of `emb-hil sim` (:mod:`hil.sim.metrics`) on
the bus trajectory (the scenario's command at k T, the clamp force carried by
CORNER_ClampForce in N, the voltage of ECU_VoltageCmd in V; one sample per ECU cycle),
the same on the one-process closed loop of the same scenario run here with the full
ECU task (:func:`reference_closed_loop`, computed once per set of inputs and then read
from :mod:`hil.run.reference_cache`), their difference, and whether the
ECU_VoltageCmd payload sequences are identical (lockstep: they are).

Realtime tolerance (:data:`REALTIME_TOLERANCE`): the agreement with the closed loop
that a realtime run of the same scenario without an ECU FAULT episode keeps:
|dIAE| <= 5 %, |dRMSE| <= 2 % (of the closed loop's value), overshoot within 1.5
percentage points, rise time within 2 ms, steady-state error within 1 % of the peak
request (N), max |voltage| within 0.5 V; settling time is reported, not bounded (the
2 % band entry moves with single late frames). A realtime run in which a stall of the
bus or of the machine tripped the ECU's sensor timeout (FAULT, 0 V until recovery)
can fall outside the tolerance, the FAULT being the designed reaction, and the summary
says which (``within_tolerance``, ``tolerance_violations``). `emb-hil bench hil`
reports a realtime run's differences to the closed loop (``realtime.vs_closed_loop``).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from firmware_model.scaling import CLAMP_FORCE, VOLTAGE
from hil.nodes.factory import NodeOptions
from hil.nodes.monitor import BusMonitor
from hil.run.reference_cache import Reference, cached_reference
from hil.scenarios import get_scenario
from hil.sim.metrics import tracking_metrics


def _bus_metrics(voltage_raw: list[int], force_raw: list[int], options: NodeOptions) -> dict:
    """The `emb-hil sim` metrics (hil.sim.metrics) on one sample per ECU cycle k = 0..n-1:
    the scenario's command at k T, the clamp force as carried by CORNER_ClampForce
    (1 N) and the voltage commands of ECU_VoltageCmd."""
    scenario = get_scenario(options.scenario)
    n = len(voltage_raw)
    t_s = np.arange(n) * options.period_s
    command_n = np.array([scenario.request_n(k * options.period_s) for k in range(n)])
    force_n = np.asarray(force_raw, dtype=float) * CLAMP_FORCE.lsb
    voltage_v = np.asarray(voltage_raw, dtype=float) * VOLTAGE.lsb
    return tracking_metrics(t_s, command_n, force_n, voltage_v, scenario.settle_from_s)


def reference_closed_loop(options: NodeOptions) -> Reference:
    """The one-process closed loop (hil.sim.closed_loop) of the same scenario and duration
    with the full ECU task (:class:`hil.sim.loop_adapter.FullEcuCycle`): voltage
    raw, measured force raw (cycles 0..n-1), ECU_VoltageCmd payloads. Computed here;
    the summary reads it through the cache (:mod:`hil.run.reference_cache`)."""
    from hil.sim.closed_loop import run_closed_loop
    from hil.sim.loop_adapter import FullEcuCycle
    from plant.corner import BrakeCorner
    from plant.physics import load_checked_params as load_params

    scenario = dataclasses.replace(get_scenario(options.scenario), duration_s=options.duration_s)
    from firmware_model.controllers import make_ecu_controller
    from firmware_model.ecu import EcuTask

    # the ECU node's controller (hil.nodes.ecu.EcuNode.create)
    adapter = FullEcuCycle(EcuTask(make_ecu_controller(options.controller, options.tables_path)))
    corner = BrakeCorner(load_params(options.params_path))
    result = run_closed_loop(scenario, adapter, corner)
    n = len(result.voltage_raw)
    return ([int(v) for v in result.voltage_raw], [int(f) for f in result.measured_force_raw[:n]],
            adapter.voltage_frames)


#: The agreement a realtime run keeps with the closed loop of the same scenario, for
#: runs without an ECU FAULT episode (see the module docstring): metric -> (kind,
#: bound); relative bounds are fractions of the closed loop's value, peak_fraction
#: bounds fractions of the peak request (N).
REALTIME_TOLERANCE: dict[str, tuple[str, float]] = {
    "iae_n_s": ("relative", 0.05),
    "rmse_n": ("relative", 0.02),
    "overshoot_pct": ("absolute", 1.5),
    "rise_time_s": ("absolute", 0.002),
    "steady_state_error_n": ("peak_fraction", 0.01),
    "max_abs_voltage_v": ("absolute", 0.5),
}


def tolerance_check(bus: dict, ref: dict, peak_n: float) -> list[str]:
    """Metrics of ``bus`` outside :data:`REALTIME_TOLERANCE` of ``ref`` (names + why)."""
    bad = []
    for key, (kind, bound) in REALTIME_TOLERANCE.items():
        a, b = bus.get(key), ref.get(key)
        if a is None or b is None:
            if a != b:
                bad.append(f"{key}: {a} vs {b}")
            continue
        limit = {"relative": abs(b) * bound, "absolute": bound,
                 "peak_fraction": peak_n * bound}[kind]
        if abs(a - b) > limit:
            bad.append(f"{key}: {a:.4g} vs {b:.4g} (limit +-{limit:.4g})")
    return bad


def run_metrics(monitor: BusMonitor, options: NodeOptions, reference: bool) -> dict[str, Any]:
    """The ``metrics`` section of the summary; ``reference``: also against the closed loop."""
    traj = monitor.trajectory
    if not traj.voltage_raw:
        return {"bus": None}
    out: dict[str, Any] = {"bus": _bus_metrics(traj.voltage_raw, traj.force_raw, options)}
    if reference and monitor.voltage_count == options.cycles:
        ref_v, ref_f, ref_frames = cached_reference(options, reference_closed_loop)
        ref = _bus_metrics(ref_v, ref_f, options)
        out["closed_loop"] = ref
        out["delta_bus_minus_closed_loop"] = {
            k: (None if out["bus"][k] is None or ref[k] is None else out["bus"][k] - ref[k])
            for k in ref
        }
        scenario = get_scenario(options.scenario)
        peak = max(scenario.request_n(k * options.period_s) for k in range(options.cycles))
        violations = tolerance_check(out["bus"], ref, peak)
        out["tolerance"] = {k: {"kind": kind, "bound": b} for k, (kind, b) in
                            REALTIME_TOLERANCE.items()}
        out["within_tolerance"] = not violations
        out["tolerance_violations"] = violations
        diff = [k for k, (a, b) in enumerate(zip(monitor.voltage_frames, ref_frames)) if a != b]
        out["voltage_frames_equal_closed_loop"] = monitor.voltage_frames == ref_frames
        out["voltage_frames_differing"] = len(diff)
        out["first_differing_cycle"] = diff[0] if diff else None
        out["max_abs_voltage_diff_v"] = max(
            (abs(a - b) * VOLTAGE.lsb for a, b in zip(traj.voltage_raw, ref_v)), default=0.0
        )
        out["max_abs_force_diff_n"] = max(
            (abs(a - b) * CLAMP_FORCE.lsb for a, b in zip(traj.force_raw, ref_f)), default=0.0
        )
    return out
