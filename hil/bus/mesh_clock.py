"""The timestamps of ``emb-mesh`` frames (:mod:`hil.bus.mesh`): send time, on the wall clock.

A frame's timestamp is its send time, the same at every receiver, as a CAN
controller's hardware stamp marks the frame on the wire (and as python-can's
``virtual`` interface stamps): the record carries the sender's ``time.monotonic()`` at
send (one clock for all processes of a machine, s), which the receiver puts on the
wall clock by adding ``time.time() - time.monotonic()`` (s), read once when its bus
opened (:func:`wall_minus_monotonic_s`, to within about a microsecond; a wall clock set
between two buses' opening shifts one against the other). So a stamp does not depend
on when the receiver reads: a recorder that reads in batches logs the same times as one
woken by every frame. A receiver's stamps never decrease (``MeshBus._stamp``): a frame
delivered after one sent later is stamped as that one (a write under way while the
receiver read its other peers: microseconds; a frame that waited in its sender's queue
for a receiver that fell behind: as long as it waited).
"""

from __future__ import annotations

import time
from collections.abc import Callable


def wall_minus_monotonic_s(samples: int = 5, monotonic: Callable[[], float] = time.monotonic,
                           wall_clock: Callable[[], float] = time.time) -> float:
    """``time.time() - time.monotonic()`` (s), from the reading whose two monotonic
    readings around the wall clock's were closest (a process preempted in between
    would otherwise shift every stamp of its bus)."""
    best_gap, offset = float("inf"), 0.0
    for _ in range(samples):
        before = monotonic()
        wall = wall_clock()
        after = monotonic()
        if after - before < best_gap:
            best_gap, offset = after - before, wall - (before + after) / 2
    return offset
