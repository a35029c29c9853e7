"""What a node's fault injector did, as the node's stats report it (JSON-ready)."""

from __future__ import annotations

from firmware_model.com_contract import load_contract, period_cycles
from hil.faults.spec import FaultPlan


def _frame_period_cycles(arbitration_id: int) -> int:
    """Cycles of the ECU task per period of a frame (its DBC cycle time over the ECU's)."""
    layout = load_contract().by_id().get(arbitration_id)
    return 1 if layout is None else period_cycles(layout.name)


def fault_report(bus, t0_s: float | None) -> dict | None:  # noqa: ANN001
    """What a node's fault wrapper did: per fault its stats (hil.faults.injector), the first and
    last affected frame (index among the fault's matching frames, identifier, time after
    ``t0_s`` in ms) and, for a fault on one 1 ms / 10 ms frame, the cycle of its first
    affected frame (k-th ClampForce / VoltageCmd = cycle k, k-th 10 ms frame = 10 k).
    None when ``bus`` injects nothing."""
    stats_fn = getattr(bus, "fault_stats", None)
    if not callable(stats_fn):
        return None
    plan: FaultPlan = bus.plan
    order = [i for i, f in enumerate(plan.faults) if f.direction == "tx"]
    order += [i for i, f in enumerate(plan.faults) if f.direction == "rx"]
    events = bus.events
    faults = []
    for index, st in zip(order, stats_fn()):
        entry = dict(st)
        mine = [e for e in events if e.fault_index == index]
        actions: dict[str, int] = {}
        for e in mine:
            actions[e.action] = actions.get(e.action, 0) + 1
        entry["actions"] = actions
        for key, ev in (("first", mine[0] if mine else None), ("last", mine[-1] if mine else None)):
            if ev is None:
                entry[key] = None
                continue
            spec = plan.faults[index]
            entry[key] = {
                "frame_index": ev.frame_index,
                "arbitration_id": f"0x{ev.arbitration_id:03X}",
                "t_ms": None if t0_s is None else round((ev.time_s - t0_s) * 1e3, 3),
                "cycle": (ev.frame_index * _frame_period_cycles(ev.arbitration_id)
                          if len(spec.frame_ids) == 1 else None),
            }
        faults.append(entry)
    return {
        "plan": plan.describe(),
        "seed": plan.seed,
        "faults": faults,
        "events": bus.tx_engine.event_count + bus.rx_engine.event_count,
    }
