"""Which CPUs the processes of a run use, and how they wait (``emb-hil run --placement``).

Lockstep is a strict ping-pong between the corner and the ECU: one integrates while the
other waits. A frame that wakes a process on another CPU costs a cross-CPU wake-up (an
interrupt to that CPU; on a VM, a halted vCPU woken through its host), one that wakes a
process on the sender's own CPU only a context switch, so the bare round trip is shorter
with both ends on one CPU than placed by the kernel or pinned to two CPUs
(`emb-hil bench hil` measures it placed by the kernel, with both ends on one CPU and
placed as the loop's corner and ECU). A waiter that busy-polls is never woken at all. So:

* ``split`` (the default): in lockstep the corner and the ECU get a CPU each (the first
  two this process may use) and **busy-poll** for their answer (:data:`LOCKSTEP_SPIN_S`,
  then they block; not at a SCHED_FIFO priority), so no frame between them wakes
  anybody; the VCU runs beside the ECU it sends to and the recorder (the ``emb-hil run``
  process: monitor and log writer) beside the corner, or both on the other CPUs where
  there are more than two;
* ``pair``: in lockstep the corner and the ECU share the first CPU (they never need to
  run at the same time) and block; the VCU and the recorder use the others;
* ``none``: the kernel places every process; everyone blocks.

In a placed run the recorder **naps** (:data:`RECORDER_NAP_S`) when nothing waits
instead of blocking, so no frame wakes it: woken by every frame, it would preempt a
busy-polling node (``split``), and on a CPU of its own each frame sent to it would wake
that CPU (``pair``). `python -m bench.recorder_share` measures the recorder's share of a
lockstep cycle (blocking, napping, no recorder) for each placement. Its log keeps every
frame in order, and on emb-mesh every frame's send time (hil.bus.mesh), however late
the recorder reads it.

Realtime runs are never placed: their priority (SCHED_FIFO) already keeps the others off
them, and paired, the corner and the ECU tasks, both released every period, would wait
for each other on the shared CPU and the ECU would overrun more often. Nor are runs on
a relayed bus (python-can-remote: every frame crosses the server's process, so pairing
the nodes saves no wake-up), nor runs on fewer than two CPUs.

Placement changes timing only; the frames, and so every lockstep result, are the same
(tested). A CPU set is applied with ``os.sched_setaffinity`` by each process itself.
"""

from __future__ import annotations

import argparse
import os
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager

from firmware_model.errors import InputError

#: the roles a plan may name: the three nodes and the run's own process
MONITOR = "monitor"
Plan = dict[str, frozenset[int]]


def _pair(mode: str, cpus: list[int], relayed: bool) -> Plan:
    if mode != "lockstep" or len(cpus) < 2 or relayed:
        return {}
    pair, rest = frozenset(cpus[:1]), frozenset(cpus[1:])
    return {"plant": pair, "ecu": pair, "vcu": rest, MONITOR: rest}


def _split(mode: str, cpus: list[int], relayed: bool) -> Plan:
    if mode != "lockstep" or len(cpus) < 2 or relayed:
        return {}
    corner, ecu, rest = frozenset(cpus[:1]), frozenset(cpus[1:2]), frozenset(cpus[2:])
    return {"plant": corner, "ecu": ecu, "vcu": rest or ecu, MONITOR: rest or corner}


def _none(mode: str, cpus: list[int], relayed: bool) -> Plan:
    return {}


PLACEMENTS: dict[str, Callable[[str, list[int], bool], Plan]] = {
    "split": _split, "pair": _pair, "none": _none}
DEFAULT_PLACEMENT = "split"

#: lockstep, corner and ECU on CPUs of their own: how long each busy-polls the bus for
#: its answer before it blocks (s); the answer takes about one node's work per cycle
#: (`emb-hil bench hil` reports that work), well below this
LOCKSTEP_SPIN_S = 3e-4
#: ... and how long the recorder then sleeps whenever nothing waits on the bus (s)
RECORDER_NAP_S = 2e-3
#: the two roles of the lockstep ping-pong
PING_PONG = ("plant", "ecu")


def busy_polling(plan: Plan) -> bool:
    """True when the plan gives the corner and the ECU CPUs of their own (``split``):
    then they may busy-poll for each other's frames (:func:`lockstep_spin` decides).
    Sharing a CPU, a busy-polling node would only keep its partner from running."""
    corner, ecu = (plan.get(role, frozenset()) for role in PING_PONG)
    return bool(corner) and bool(ecu) and not corner & ecu


def lockstep_spin(plan: Plan, rt_priority: int = 0) -> dict[str, float]:
    """Role -> how long it busy-polls for its next frame in lockstep (s); roles not
    named block at once. Nobody busy-polls at a SCHED_FIFO ``rt_priority`` > 0: a
    real-time task that busy-polls keeps the normal-priority VCU and recorder, which
    share its CPU, from running at all."""
    if not busy_polling(plan) or rt_priority > 0:
        return {}
    return dict.fromkeys(PING_PONG, LOCKSTEP_SPIN_S)


def recorder_nap(plan: Plan) -> float:
    """How long the recorder sleeps when nothing waits (s); 0: it blocks on the bus.
    It naps in every placed (lockstep) run: woken by every frame it preempts a
    busy-polling node (``split``), and on a CPU of its own each frame sent to it wakes
    that CPU (``pair``; `python -m bench.recorder_share` measures both)."""
    return RECORDER_NAP_S if plan else 0.0


def add_placement_argument(parser: argparse.ArgumentParser, more_help: str = "") -> None:
    """The ``--placement`` flag of `emb-hil run` and `emb-hil bench hil`."""
    parser.add_argument("--placement", choices=sorted(PLACEMENTS), default=DEFAULT_PLACEMENT,
                        help="CPUs of the processes in lockstep: 'split' (default) gives the "
                        "corner and the ECU a CPU each, busy-polling for each other's frames, "
                        "the VCU beside the ECU, the recording process beside the corner; "
                        "'pair' puts the corner and the ECU on one CPU, the VCU and the "
                        "recording process on the others; in both the recording process naps "
                        "instead of blocking on the bus (hil/timing/placement.py); 'none' leaves it "
                        f"to the kernel{more_help}")


def available_cpus() -> list[int]:
    """The CPUs this process may run on, sorted (all of them where affinity is unknown)."""
    if hasattr(os, "sched_getaffinity"):
        return sorted(os.sched_getaffinity(0))
    return list(range(os.cpu_count() or 1))


def plan_for(policy: str, mode: str, cpus: Iterable[int] | None = None, *,
             relayed: bool = False) -> Plan:
    """Role -> CPU set for ``policy`` in ``mode`` (``cpus``: those to use, default this
    process's; ``relayed``: the bus relays every frame, hil.bus.selection.BusSpec.relayed);
    roles not named are not placed."""
    try:
        rule = PLACEMENTS[policy]
    except KeyError:
        raise InputError(f"--placement {policy!r}: unknown (choose from "
                         f"{', '.join(sorted(PLACEMENTS))})") from None
    return rule(mode, sorted(cpus) if cpus is not None else available_cpus(), relayed)


def parse_cpus(text: str) -> frozenset[int]:
    """``"0"`` or ``"1,2"`` -> a CPU set (InputError naming the flag when malformed)."""
    try:
        cpus = frozenset(int(part) for part in text.split(",") if part.strip())
    except ValueError:
        raise InputError(f"--cpus {text!r}: expected CPU numbers separated by commas") from None
    if not cpus:
        raise InputError(f"--cpus {text!r}: expected at least one CPU number")
    if min(cpus) < 0:
        raise InputError(f"--cpus {text!r}: expected CPU numbers >= 0")
    missing = cpus - set(available_cpus())
    if missing:
        raise InputError(f"--cpus {text!r}: CPU {cpus_argv(frozenset(missing))} not available "
                         f"(this process may use {cpus_argv(frozenset(available_cpus()))})")
    return cpus


def cpus_argv(cpus: frozenset[int]) -> str:
    """A CPU set as the ``--cpus`` text, e.g. ``"0"`` or ``"1,2"``."""
    return ",".join(str(c) for c in sorted(cpus))


def pin_self(cpus: frozenset[int]) -> str:
    """Pin the calling thread (and threads it starts later) to ``cpus``; returns what
    was applied, e.g. ``"0"``, or why not (never raises: placement is an optimisation)."""
    if not cpus:
        return "any"
    if not hasattr(os, "sched_setaffinity"):
        return "any (no sched_setaffinity on this platform)"
    try:
        os.sched_setaffinity(0, cpus)
    except OSError as err:
        return f"any ({cpus_argv(cpus)} refused: {err.strerror})"
    return cpus_argv(cpus)


@contextmanager
def pinned(cpus: frozenset[int] | None) -> Iterator[str]:
    """Run the block pinned to ``cpus`` (None or empty: unchanged); the calling thread's
    CPU set is restored afterwards, on every exit path."""
    if not cpus or not hasattr(os, "sched_getaffinity"):
        yield "any"
        return
    before = os.sched_getaffinity(0)
    try:
        yield pin_self(cpus)
    finally:
        try:
            os.sched_setaffinity(0, before)
        except OSError:
            pass
