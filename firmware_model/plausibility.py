"""Signal plausibility checks of the ECU task (integer only, pure functions).

Clamp-force gradient check: the measured clamp force (raw uint16, 1 N LSB, 0..50 000)
cannot change faster than the brake can move. A sample ``elapsed_cycles`` task cycles
(1 ms) after the last *accepted* one is plausible iff

    |sample_raw - reference_raw| <= max_step_n_per_cycle * elapsed_cycles

(``EcuConfig.force_gradient_max_n_per_cycle``; its derivation from the plant is in
firmware_model/ecu_config.py). The bound grows with the cycles since the last accepted
sample, so after a gap (lost frames, a FAULT period in which the brake opened) a real
change is accepted as soon as it is physically possible, and a rejected sample never
locks the check out for good: after ``ceil(50 000 / max_step)`` cycles any value in the
signal's range passes. Integers only: the product is at most 50 000 * 50 000 < 2^32,
and ``elapsed_cycles`` is capped before the multiplication, so it stays < 2^31.
"""

from __future__ import annotations

from firmware_model.scaling import CLAMP_FORCE

__all__ = ["force_gradient_plausible", "FORCE_SPAN_RAW"]

#: full span of a valid clamp-force sample, raw (1 N)
FORCE_SPAN_RAW = CLAMP_FORCE.valid_max - CLAMP_FORCE.valid_min


def force_gradient_plausible(
    reference_raw: int, sample_raw: int, elapsed_cycles: int, max_step_n_per_cycle: int
) -> bool:
    """True when ``sample_raw`` is reachable from ``reference_raw`` in ``elapsed_cycles``.

    ``reference_raw``, ``sample_raw``: raw clamp force (1 N); ``elapsed_cycles`` >= 1:
    task cycles since the reference was accepted; ``max_step_n_per_cycle`` >= 1 (N/cycle).
    """
    cap = FORCE_SPAN_RAW // max_step_n_per_cycle + 1  # beyond this, every value passes
    bound = max_step_n_per_cycle * min(elapsed_cycles, cap)
    step = sample_raw - reference_raw
    return -bound <= step <= bound
