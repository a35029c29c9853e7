"""The recorder of a run: every frame on the bus into the logs and the bus monitor.

:func:`recorder_recv` is the recorder's receive (it naps instead of blocking where the
placement asks it to, so no frame wakes it); :func:`_record_until` reads until a
deadline or a quiet bus; after a node died, :func:`_record_reaction` records the
survivors' reaction up to frames stamped ``AFTER_FAILURE_S`` after the death, however
far the recorder lags the bus; :func:`bus_conflict` names a contract frame ID with two
senders on the bus (emb-mesh knows each frame's sending node), except the IDs a fault
plan babbles on purpose (:func:`babbled_ids`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import can

from hil.bus.selection import bus_gone_errors
from hil.logs.writer import CanLogs
from hil.nodes.factory import NodeOptions
from hil.nodes.monitor import BusMonitor


class RunFailed(RuntimeError):
    """The run could not complete (message says why)."""


QUIET_S = 0.1  # after the last voltage frame: the bus counts as done after this silence
DRAIN_MAX_S = 2.0
AFTER_FAILURE_S = 0.1  # a node died: record the others this long before stopping them
# ... and wait at most this long (wall time) for a recorder that lags the bus to read them
AFTER_FAILURE_MAX_S = 5.0
# a frame stamp further than this from time.time() is not on the wall clock (a bus whose
# stamps are the device's own): the reaction is then recorded for AFTER_FAILURE_S only
WALL_STAMP_TOLERANCE_S = 60.0


def recorder_recv(bus, nap_s: float,  # noqa: ANN001 - can.BusABC
                  sleep: Callable[[float], None] = time.sleep) -> can.Message | None:
    """The recorder's next frame, or None. ``nap_s`` > 0: one poll, and when nothing
    waits a sleep of ``nap_s`` (no frame ever wakes it; hil.timing.placement.recorder_nap);
    0: blocks on the bus for up to 50 ms. A bus whose transport is gone: RunFailed."""
    try:
        msg = bus.recv(0.0 if nap_s else 0.05)
    except bus_gone_errors() as err:
        raise RunFailed(f"bus lost: {err!r}") from err
    if msg is None and nap_s:
        sleep(nap_s)
    return msg


def babbled_ids(options: NodeOptions) -> frozenset[int]:
    """The identifiers a ``--fault babble`` plan makes the nodes send on purpose (every
    node wraps its bus with the plan, so several nodes may send them: no conflict)."""
    plan = options.fault_plan
    if plan is None:
        return frozenset()
    return frozenset(int(f.param("id")) for f in plan.faults  # type: ignore[call-overload]
                     if f.kind == "babble")


def bus_conflict(mon_bus: can.BusABC, monitor: BusMonitor,
                 injected: frozenset[int] = frozenset()) -> str | None:
    """The bus conflict (one line) the recorder's bus shows so far, None when none or
    when the bus cannot tell who sent a frame (only ``emb-mesh`` can: ``id_senders``).
    ``injected``: identifiers sent by several nodes on purpose (:func:`babbled_ids`)."""
    senders = getattr(mon_bus, "id_senders", None)
    if senders is None:
        return None
    monitor.check_senders({i: pids for i, pids in senders().items() if i not in injected})
    return monitor.conflict_text()


def _record_until(mon_bus, log: CanLogs, monitor: BusMonitor, end_s: float,  # noqa: ANN001
                  quiet_s: float = math.inf) -> None:
    """Record frames until ``end_s`` (time.perf_counter), or until the bus has been
    quiet for ``quiet_s``; a bus that is gone ends it."""
    quiet_until = time.perf_counter() + quiet_s
    while time.perf_counter() < min(end_s, quiet_until):
        try:
            msg = mon_bus.recv(0.01)
        except bus_gone_errors():
            return
        if msg is not None:
            log.write(msg)
            monitor.on_message(msg)
            quiet_until = time.perf_counter() + quiet_s


def _record_reaction(mon_bus, log: CanLogs, monitor: BusMonitor,  # noqa: ANN001
                     noticed_wall_s: float, wall: Callable[[], float] = time.time,
                     now: Callable[[], float] = time.perf_counter) -> None:
    """A node died (noticed at ``noticed_wall_s``, time.time()): record the survivors'
    reaction before they are stopped, up to the first frame stamped AFTER_FAILURE_S
    after that moment, for at least AFTER_FAILURE_S and at most AFTER_FAILURE_MAX_S of
    wall time; a bus quiet for QUIET_S (after the minimum) or gone ends it.

    By the frame stamps, not by the wall time alone: this process reads the bus at
    normal priority, beside SCHED_FIFO nodes (and, on python-can-remote, a SCHED_FIFO
    relay that keeps a CPU busy), so on a loaded 2-CPU machine it can read frames
    hundreds of ms after they were sent; AFTER_FAILURE_S of reading would then stop
    before the reaction was read, and the frames still queued for it would be lost
    with the nodes. Frame stamps are send times on the wall clock on emb-mesh
    (hil.bus.mesh_clock) and relay times on python-can-remote (python-can's virtual
    bus in its server); stamps off the wall clock by more than
    WALL_STAMP_TOLERANCE_S count as caught up (the wall-time window only)."""
    start = now()
    target = noticed_wall_s + AFTER_FAILURE_S
    caught_up = False
    last_frame = start
    while True:
        t = now()
        if t - start >= AFTER_FAILURE_MAX_S:
            return
        if t - start >= AFTER_FAILURE_S and (caught_up or t - last_frame >= QUIET_S):
            return
        try:
            msg = mon_bus.recv(0.01)
        except bus_gone_errors():
            return
        if msg is None:
            continue
        log.write(msg)
        monitor.on_message(msg)
        last_frame = now()
        stamp = msg.timestamp
        if stamp >= target or abs(stamp - wall()) > WALL_STAMP_TOLERANCE_S:
            caught_up = True
