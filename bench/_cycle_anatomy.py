"""Where a lockstep loop's wall time goes, cycle by cycle, from its voltage frames' times.

Cycle k of a lockstep run ends when the ECU sends ECU_VoltageCmd k, so the differences
of the voltage frames' timestamps are the cycles' wall durations, when the bus stamps a
frame with its send time (emb-mesh does, :mod:`hil.bus.mesh`, and python-can's
``virtual``; python-can-remote's frames carry its relay's stamps; a bus that stamps on
receipt adds the recorder's own delays). A wall-clock stamp is a double: 0.24 us apart. The cycles
are not alike (architecture.md, cycle semantics):

* a **request cycle** (k % 10 == 0, k > 0) cannot run before the VCU's
  VCU_BrakeRequest k, which the VCU sends when the corner's CORNER_MotorState of cycle
  k reaches it: a third process, woken once per 10 cycles, on the critical path;
* the cycle after it (k % 10 == 1) starts while ECU_Status of cycle k - 1 reaches the
  VCU, beside the ECU;
* every other cycle is **plain**: one round trip between the corner and the ECU, and
  their work.

:func:`cycle_anatomy` gives each kind's median (robust to the machine's stalls, which
hit any kind) and what the two VCU kinds add to the average cycle.
"""

from __future__ import annotations

from collections.abc import Sequence
from statistics import median

from hil.nodes.vcu import REQUEST_EVERY


def cycle_anatomy(voltage_stamps_s: Sequence[float],
                  every: int = REQUEST_EVERY) -> dict | None:
    """Median wall duration (ms) of the plain, request and after-request cycles of a
    lockstep run whose ECU_VoltageCmd ``k`` was stamped ``voltage_stamps_s[k]`` (s,
    non-decreasing), and ``vcu_share_ms``: what the request cycles and those after them
    add to the average cycle over plain ones, ``((request - plain) + (after - plain)) /
    every``. None for fewer than ``2 * every + 1`` stamps (too few of each kind)."""
    if len(voltage_stamps_s) < 2 * every + 1:
        return None
    kinds: dict[str, list[float]] = {"plain": [], "request": [], "after_request": []}
    for k in range(1, len(voltage_stamps_s)):
        ms = (voltage_stamps_s[k] - voltage_stamps_s[k - 1]) * 1e3
        phase = k % every
        kinds["request" if phase == 0 else "after_request" if phase == 1 else "plain"].append(ms)
    med = {kind: median(values) for kind, values in kinds.items()}
    return {
        "cycles": len(voltage_stamps_s) - 1,
        "plain_median_ms": med["plain"],
        "request_median_ms": med["request"],
        "after_request_median_ms": med["after_request"],
        "vcu_share_ms": ((med["request"] - med["plain"]) + (med["after_request"] - med["plain"]))
        / every,
    }
