"""The lockstep loop's floor: the loop of null nodes, placed and waiting as the real one.

:func:`loop_floor` runs ``null-plant``, ``null-ecu`` and ``null-vcu``
(:mod:`bench.nodes.null`: the real nodes' frames, identifiers, lengths and pacing, with no
work) as node processes on the bus, with the CPUs and the busy-polling of a lockstep
run's corner, ECU and VCU (``plan``, hil.timing.placement), and this thread as the recorder
(on the recorder's CPUs, napping as a run's does, every frame through a
:class:`hil.nodes.monitor.BusMonitor`, no log). Its cycle is what the harness and the
bus cost a lockstep cycle: the floor under the loop of the real nodes; its cycles one by
one (:mod:`bench._cycle_anatomy`) show which of them cost more than a round trip.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from bench._cycle_anatomy import cycle_anatomy
from hil.bus.selection import BusSpec, close_bus, open_bus
from hil.nodes.factory import NodeOptions
from hil.nodes.monitor import ID_VOLTAGE, BusMonitor
from hil.process.supervisor import Supervisor
from hil.run.hosts import ProcessNodes
from hil.run.recorder import recorder_recv
from hil.timing.placement import MONITOR, Plan, lockstep_spin, pinned, recorder_nap

LIMIT_S = 120.0  # wall time a floor loop may take at most
CHECK_EVERY_S = 0.1


def loop_floor(spec: BusSpec, supervisor: Supervisor, workdir: Path, options: NodeOptions,
               plan: Plan) -> dict:
    """Wall time per cycle (ms) of ``options.cycles`` lockstep cycles of null nodes,
    from the go signal to the last ECU_VoltageCmd, and each null node's CPUs and
    busy-polling from its own stats; raises RuntimeError when a node dies, the bus goes
    or the loop does not finish within :data:`LIMIT_S`."""
    roles = {role: f"null-{role}" for role in ("plant", "ecu", "vcu")}
    sub = Path(tempfile.mkdtemp(prefix="floor-", dir=workdir))
    nodes = ProcessNodes(
        supervisor, spec, "lockstep", options, sub, roles=tuple(roles.values()),
        placement={roles[r]: cpus for r, cpus in plan.items() if r in roles},
        spin_s={roles[r]: s for r, s in lockstep_spin(plan, options.rt_priority).items()})
    monitor = BusMonitor(options.period_s)
    nap_s = recorder_nap(plan)
    bus = None
    stats: dict[str, dict] = {}
    try:
        nodes.start()
        bus = open_bus(spec)
        nodes.wait_ready()
        with pinned(plan.get(MONITOR)):
            t0 = last = time.perf_counter()
            nodes.go(t0)
            deadline, next_check = t0 + LIMIT_S, t0 + CHECK_EVERY_S
            while monitor.voltage_count < options.cycles:
                msg = recorder_recv(bus, nap_s)  # RunFailed (a RuntimeError): bus lost
                now = time.perf_counter()
                if msg is not None:
                    monitor.on_message(msg)
                    if msg.arbitration_id == ID_VOLTAGE:
                        last = now
                if now >= next_check:
                    next_check = now + CHECK_EVERY_S
                    failed = nodes.failures()
                    if failed:
                        raise RuntimeError(f"loop floor: {nodes.describe(failed)}")
                    if now > deadline:
                        raise RuntimeError(f"loop floor: {monitor.voltage_count} of "
                                           f"{options.cycles} cycles in {LIMIT_S:.0f} s")
    finally:
        close_bus(bus)
        stats = nodes.stop()
    cycles = monitor.voltage_count
    return {"cycles": cycles, "loop_wall_s": last - t0, "cycle_ms": (last - t0) / cycles * 1e3,
            "anatomy": cycle_anatomy(monitor.trajectory.voltage_stamp_s),
            "nodes": {role: {"cpus": stats.get(name, {}).get("cpus"),
                             "lockstep_spin_s": stats.get(name, {}).get("lockstep_spin_s")}
                      for role, name in roles.items()}}
