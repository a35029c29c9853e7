"""The summary of an `emb-hil run`: JSON-ready dict, terminal lines, plot.

Built from what the bus carried (:class:`hil.nodes.monitor.BusMonitor`) and what the
nodes report (their frame counts, E2E/timeout counters and task timing):

* ``metrics``: the control metrics of `emb-hil sim` (:mod:`hil.sim.metrics`) computed on
  the bus trajectory (``bus``: the scenario's command at k T, the clamp force carried by
  CORNER_ClampForce, the voltage of ECU_VoltageCmd; one sample per ECU cycle), the
  same on the one-process closed loop of the same scenario (``closed_loop``, run here
  with the full ECU task), their difference, and whether the ECU_VoltageCmd payload
  sequences are identical (lockstep: they are); ``within_tolerance`` checks the
  metrics against :data:`REALTIME_TOLERANCE`;
* ``frames``: per identifier, frames seen on the bus, sent by their sender, received
  by each receiver, lost (alive-counter gaps seen by the monitor, and sent minus
  received per receiver), E2E CRC errors seen by the monitor and the receiving COM
  layer's own counts (``receiver_checks``: E2E errors, range/length errors, cycles
  timed out, valid frames);
* ``ecu_state_history``: ECU_Status state transitions (cycle, time, state);
* ``timing``: realtime period jitter p50/p99/max, release latency, overruns per node,
  the first overruns diagnosed from the task's own clocks (``overrun_causes``,
  :func:`hil.timing.clock.overrun_cause`);
* ``voltage_frames_sha256``: digest of the ECU_VoltageCmd payload sequence (two
  lockstep runs of one scenario give the same digest);
* ``wall_s``, ``sim_s``, ``sim_s_per_wall_s``;
* ``faults`` (only with ``--fault``): the plan, per node and fault what its wrapper
  did (frames matched, affected, per action: dropped / flipped / delayed / ...; first
  and last affected frame with its cycle and time) and the ``reaction`` in ECU cycles
  from the first affected frame: the ECU's state change (its own state history, exact
  cycles), the first ECU_Status reporting it on the bus, the first ECU_VoltageCmd on
  the bus with 0 V and DriveEnable 0, the return to the state before, and the corner
  driver watchdog trips. Only the listener's bus is never wrapped: ``frames`` is the
  wire (after the senders' faults).

The sections are built beside this module: :mod:`hil.run.summary_frames` (``frames``),
:mod:`hil.run.summary_metrics` (``metrics``, the realtime tolerance),
:mod:`hil.run.summary_faults` (``faults``); the terminal lines are
:mod:`hil.run.summary_text`, the figure :mod:`hil.run.summary_plot`.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

from hil.nodes.factory import NodeOptions
from hil.nodes.monitor import BusMonitor
from hil.run.summary_faults import ACTION_TOTALS, fault_summary
from hil.run.summary_frames import RECEIVERS, ROLE_OF_DBC_NODE, SENDERS, frame_summary
from hil.run.summary_metrics import (
    REALTIME_TOLERANCE,
    reference_closed_loop,
    run_metrics,
    tolerance_check,
)
from hil.run.summary_plot import plot
from hil.run.summary_text import cause_text, fault_lines, terminal_lines, work_text

#: importable from here as before the split into the summary_* modules
__all__ = [
    "ACTION_TOTALS", "REALTIME_TOLERANCE", "RECEIVERS", "ROLE_OF_DBC_NODE", "SENDERS",
    "build_summary", "cause_text", "fault_lines", "fault_summary", "plot",
    "reference_closed_loop", "summary_json", "terminal_lines", "tolerance_check",
    "voltage_digest", "work_text", "write_json",
]

#: the metrics need a sample step: fewer ECU cycles than this give no metrics
MIN_METRIC_CYCLES = 2


def voltage_digest(frames: list[bytes]) -> str:
    """SHA-256 of the ECU_VoltageCmd payloads in order, each prefixed by its length."""
    h = hashlib.sha256()
    for data in frames:
        h.update(bytes([len(data)]) + data)
    return h.hexdigest()


def build_summary(result, cfg, reference: bool = True) -> dict[str, Any]:  # noqa: ANN001
    """The summary dict of a :class:`hil.run.loop.RunResult` for :class:`hil.run.loop.RunConfig`."""
    monitor: BusMonitor = result.monitor
    options: NodeOptions = cfg.options
    sim_s = monitor.voltage_count * options.period_s
    timing = {
        role: stats["timing"] for role, stats in result.node_stats.items() if "timing" in stats
    }
    summary: dict[str, Any] = {
        "scenario": options.scenario,
        "mode": cfg.mode,
        "ecu_impl": options.ecu_impl,
        "bus": result.bus_description,
        "cycles_planned": options.cycles,
        "cycles_completed": monitor.voltage_count,
        "sim_s": sim_s,
        "wall_s": result.wall_s,
        "loop_wall_s": result.loop_wall_s,
        "phases_s": result.phases_s,
        "placement": result.placement or {},
        # how the processes waited (hil.timing.placement): the nodes' lockstep busy-polling (s,
        # their own stats) and the recorder's nap (s, 0: it blocked on the bus)
        "waiting": {
            # threads of --bus virtual never busy-poll (hil.run.hosts.ThreadNodes)
            "lockstep_spin_s": {role: s.get("lockstep_spin_s", 0.0)
                                for role, s in sorted(result.node_stats.items())},
            "recorder_nap_s": result.recorder_nap_s,
        },
        "sim_s_per_wall_s": sim_s / result.loop_wall_s if result.loop_wall_s > 0 else None,
        "ok": result.error is None,
        "error": result.error,
        "voltage_frames_sha256": voltage_digest(monitor.voltage_frames),
        "metrics": _metrics(monitor, options, reference),
        "frames": frame_summary(monitor, result.node_stats),
        "ecu_state_history": monitor.state_history,
        "timing": timing,
        "nodes": result.node_stats,
    }
    faults = fault_summary(monitor, options, result.node_stats)
    if faults is not None:
        summary["faults"] = faults
    return summary


def _metrics(monitor: BusMonitor, options: NodeOptions, reference: bool) -> dict[str, Any]:
    """The ``metrics`` section; a run of fewer than MIN_METRIC_CYCLES cycles (e.g.
    ``--duration 0.001``, or interrupted after its first cycle) has none, and says why."""
    cycles = len(monitor.trajectory.voltage_raw)
    if 0 < cycles < MIN_METRIC_CYCLES:
        return {"bus": None, "note": f"no metrics for a run of {cycles} cycle(s) "
                f"(at least {MIN_METRIC_CYCLES} needed)"}
    return run_metrics(monitor, options, reference)


def summary_json(summary: dict[str, Any]) -> str:
    """The summary as the text of its JSON file."""
    return json.dumps(summary, indent=2, sort_keys=False) + "\n"


def write_json(summary: dict[str, Any], path: Path) -> None:
    """Write the summary to ``path`` atomically (a failed write leaves no partial file)."""
    from hil.outputs import write_text

    write_text(path, summary_json(summary))
