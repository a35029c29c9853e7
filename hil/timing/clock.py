"""Pacing of the node loops: lockstep (frames) and realtime (wall clock).

Lockstep has no clock: a node acts when the frames of cycle k are complete and
simulated time is ``k * period_s`` (:class:`LockstepClock` just counts). Realtime
uses :class:`RealtimeClock`, a periodic release schedule ``t0 + k * period_s`` on an
injectable monotonic clock (``now``) and waiter (``wait``), so tests can drive it with
a fake clock. :class:`PeriodStats` measures what a task's scheduler reports on a rig:

* period jitter: ``|start_k - start_{k-1} - period_s|`` per cycle (seconds),
  reported as p50 / p99 / max;
* release latency: ``start_k - release_k``;
* deadline overrun: a cycle whose work ended after its deadline
  ``release_k + period_s`` (the next release). Late cycles are not skipped: the task
  catches up, as a cooperative 1 kHz loop does.
"""

from __future__ import annotations

import contextlib
import gc
import os
import time
from array import array
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Protocol

Now = Callable[[], float]
#: ``wait(deadline_s)``: block until about ``deadline_s`` (on the ``now`` clock)
Wait = Callable[[float], None]


@dataclass
class LockstepClock:
    """Simulated time advanced one period per completed cycle."""

    period_s: float
    cycle: int = 0

    @property
    def time_s(self) -> float:
        return self.cycle * self.period_s

    def advance(self) -> int:
        """Complete the current cycle; return the new cycle number."""
        self.cycle += 1
        return self.cycle


def percentile(sorted_values: list[float], q: float) -> float:
    """Nearest-rank percentile ``q`` in [0, 100] of a sorted list (0.0 when empty)."""
    if not sorted_values:
        return 0.0
    rank = max(1, int(-(-q * len(sorted_values) // 100)))
    return sorted_values[min(rank, len(sorted_values)) - 1]


OVERRUN_LOG = 50  # overrun release times kept per task (the count is always complete)


@dataclass
class PeriodStats:
    """Timing of a periodic task: jitter, release latency, overruns (seconds)."""

    period_s: float
    # one start and one release latency per cycle, as C doubles: 16 bytes a cycle (a list
    # of Python floats needs about 66: a pointer and a float object each), so an hour at
    # 1 kHz keeps 58 MB per task, not 236
    starts_s: array = field(default_factory=lambda: array("d"))
    latencies_s: array = field(default_factory=lambda: array("d"))
    overruns: int = 0
    cycles: int = 0
    max_exec_s: float = 0.0
    overrun_releases_s: list[float] = field(default_factory=list)  # first OVERRUN_LOG of them

    def record(self, release_s: float, start_s: float, end_s: float) -> bool:
        """One cycle released at ``release_s`` ran from ``start_s`` to ``end_s``;
        returns whether it overran its deadline."""
        self.cycles += 1
        self.starts_s.append(start_s)
        self.latencies_s.append(start_s - release_s)
        self.max_exec_s = max(self.max_exec_s, end_s - start_s)
        if end_s > release_s + self.period_s:
            self.overruns += 1
            if len(self.overrun_releases_s) < OVERRUN_LOG:
                self.overrun_releases_s.append(release_s)
            return True
        return False

    def jitters_s(self) -> list[float]:
        s = self.starts_s
        return [abs(b - a - self.period_s) for a, b in zip(s, s[1:], strict=False)]

    def summary(self) -> dict[str, float | int]:
        """p50/p99/max period jitter and release latency in ms; overrun count."""
        jit = sorted(self.jitters_s())
        lat = sorted(self.latencies_s)
        return {
            "period_ms": self.period_s * 1e3,
            "cycles": self.cycles,
            "jitter_p50_ms": percentile(jit, 50) * 1e3,
            "jitter_p99_ms": percentile(jit, 99) * 1e3,
            "jitter_max_ms": (jit[-1] if jit else 0.0) * 1e3,
            "latency_p50_ms": percentile(lat, 50) * 1e3,
            "latency_p99_ms": percentile(lat, 99) * 1e3,
            "latency_max_ms": (lat[-1] if lat else 0.0) * 1e3,
            "max_exec_ms": self.max_exec_s * 1e3,
            "overruns": self.overruns,
            # on the machine's monotonic clock (perf_counter, shared by the processes of a
            # run): lets overruns of different nodes be matched in time
            "overrun_releases_s": list(self.overrun_releases_s),
        }


#: a moment of a task cycle: (wall s on the ``now`` clock, this thread's CPU s, the
#: thread's run-queue wait so far in s, or None where the kernel does not tell)
Moment = tuple[float, float, float | None]
CAUSES = ("previous cycle late", "slept late", "runnable, not run", "held while spinning",
          "held during work", "long work")


def overrun_cause(release_s: float, period_s: float, spin_s: float, prev_end: Moment | None,
                  spin_entry: Moment | None, start: Moment, end: Moment,
                  sleep_wait_s: float | None = None) -> dict:
    """Where the time of an overrun cycle went, from the task's own clocks (ms).

    The task ends its previous cycle (``prev_end``), sleeps until ``spin_s`` before the
    release, busy-waits (``spin_entry``: when it began to; None when it never did, e.g.
    ``spin_s`` = 0 or back from its sleep after the release), then works from ``start``
    to ``end``. Its CPU time (``time.thread_time``) advances only while it runs (on
    Linux with CONFIG_PARAVIRT_TIME_ACCOUNTING, time stolen by the hypervisor does not
    count; interrupt time does without CONFIG_IRQ_TIME_ACCOUNTING); its run-queue wait
    (schedstat ``run_delay``) while it was runnable but another task had the CPU. So,
    against the planned wake-up ``release_s - spin_s``:

    * ``previous_cycle_late_ms``: the previous cycle itself ended after it;
    * ``slept_late_ms``: back from the sleep later than planned while not runnable: its
      timer fired late, or the vCPU was not running;
    * ``runnable_not_run_ms``: back later because, runnable, it waited for the CPU (a
      task of equal or higher priority, a kernel that does not preempt, the kernel's
      server for normal tasks): the run-queue wait since its last sleep began
      (``sleep_wait_s``: the wait counter then; else since ``prev_end``, an upper bound);
    * ``held_while_spinning_ms`` (None without a busy-wait), ``held_during_work_ms``:
      wall time not spent running (the host took the vCPU, or another task did);
      ``work_cpu_ms``: the work's CPU time.

    The parts cover the whole span from the planned wake-up to the end of the work, so
    "slept late" counts from ``spin_s`` before the release and "long work" includes the
    cycle's normal work; they add up to ``late_ms`` + the period + ``spin_s`` less the
    busy-wait's own CPU. ``cause`` names the largest part (:data:`CAUSES`). A thread
    waiting for Python's GIL (nodes as threads, ``--bus virtual``) or blocked in a send
    sleeps as far as the kernel knows: that shows as slept late or held.
    """
    wake_due = release_s - spin_s
    woke = spin_entry if spin_entry is not None else start
    prev_end_s = prev_end[0] if prev_end is not None else wake_due
    carried = max(0.0, min(woke[0], prev_end_s) - wake_due)
    late = max(0.0, woke[0] - max(wake_due, prev_end_s))
    waited = 0.0
    since = sleep_wait_s if sleep_wait_s is not None else (prev_end[2] if prev_end else None)
    if since is not None and woke[2] is not None:
        waited = min(late, max(0.0, woke[2] - since))
    held_spin = None
    if spin_entry is not None:
        held_spin = max(0.0, (start[0] - spin_entry[0]) - (start[1] - spin_entry[1]))
    work_cpu = max(0.0, end[1] - start[1])
    held_work = max(0.0, (end[0] - start[0]) - work_cpu)
    parts = dict(zip(CAUSES, (carried, late - waited, waited, held_spin or 0.0, held_work,
                              work_cpu), strict=True))
    return {
        "release_s": release_s,
        "late_ms": (end[0] - release_s - period_s) * 1e3,  # past the deadline
        "previous_cycle_late_ms": carried * 1e3,
        "slept_late_ms": (late - waited) * 1e3,
        "runnable_not_run_ms": waited * 1e3,
        "held_while_spinning_ms": None if held_spin is None else held_spin * 1e3,
        "held_during_work_ms": held_work * 1e3,
        "work_cpu_ms": work_cpu * 1e3,
        "cause": max(parts, key=parts.__getitem__),
    }


def count_causes(causes: list[dict]) -> dict[str, int]:
    """How many of the diagnosed overruns each cause explains best."""
    return {c: sum(1 for d in causes if d["cause"] == c) for c in CAUSES}


class RunQueueWait:
    """The calling thread's run-queue wait so far (s), from ``/proc/thread-self/schedstat``
    (Linux, CONFIG_SCHED_INFO; its second field, ns); None where it cannot be read. Open
    it on the thread it is to measure; one ``pread`` per call (microseconds;
    `python -m bench.cpu_charge` measures what these reads add to a cycle)."""

    def __init__(self) -> None:
        try:
            self._fd: int | None = os.open("/proc/thread-self/schedstat", os.O_RDONLY)
        except OSError:
            self._fd = None

    def __call__(self) -> float | None:
        if self._fd is None:
            return None
        try:
            return int(os.pread(self._fd, 96, 0).split()[1]) * 1e-9
        except (OSError, IndexError, ValueError):
            return None

    def close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None


class WaitObserver(Protocol):
    """Told where a :func:`sleep_then_spin` wait is (hil.timing.diagnosis.CycleDiagnosis)."""

    def waiting(self) -> None: ...

    def sleeping(self) -> None: ...

    def spinning(self) -> None: ...


def sleep_then_spin(now: Now = time.perf_counter, spin_s: float = 2e-4, *,
                    sleep: Callable[[float], None] = time.sleep,
                    observer: WaitObserver | None = None) -> Wait:
    """A waiter that sleeps until ``spin_s`` before the deadline, then busy-waits;
    ``observer`` is told when a wait begins, when it sleeps and when it busy-waits (a
    busy-wait only if the sleep ended before the deadline)."""

    def wait(deadline_s: float) -> None:
        if observer is not None:
            observer.waiting()
        remaining = deadline_s - now()
        if remaining > spin_s:
            if observer is not None:
                observer.sleeping()
            sleep(remaining - spin_s)
        if now() < deadline_s:
            if observer is not None:
                observer.spinning()
            while now() < deadline_s:
                pass

    return wait


class RealtimeClock:
    """Releases cycle k at ``t0 + k * period_s`` on the ``now`` clock."""

    def __init__(
        self,
        period_s: float,
        *,
        now: Now = time.perf_counter,
        wait: Wait | None = None,
        skip_missed: bool = False,
    ) -> None:
        if period_s <= 0:
            raise ValueError("period_s must be > 0")
        self.period_s = period_s
        self.now = now
        self.wait = wait if wait is not None else sleep_then_spin(now)
        self.skip_missed = skip_missed
        self.t0_s: float | None = None
        self.cycle = 0  # schedule slot of the next release
        self.missed_releases = 0
        self.stats = PeriodStats(period_s)
        #: the last cycle run: (slot, release, start, end, overran), times on ``now``
        self.last: tuple[int, float, float, float, bool] | None = None

    def start(self, t0_s: float | None = None) -> None:
        """Fix the schedule origin (default: now); cycle 0 is released at t0."""
        self.t0_s = self.now() if t0_s is None else t0_s
        self.cycle = 0

    def release_s(self, cycle: int | None = None) -> float:
        if self.t0_s is None:
            raise RuntimeError("RealtimeClock.start() not called")
        k = self.cycle if cycle is None else cycle
        return self.t0_s + k * self.period_s

    def run_cycle(self, work: Callable[[int], object]) -> object:
        """Wait for the current slot's release, run ``work(slot)``, record timing.

        With ``skip_missed`` a release whose whole period has already passed is
        skipped (counted in ``missed_releases``), as an RTOS drops an activation
        that is late by a full period; otherwise late cycles run back to back.
        """
        if self.skip_missed:
            late_slots = int((self.now() - self.release_s()) // self.period_s)
            if late_slots >= 1:
                self.cycle += late_slots
                self.missed_releases += late_slots
        release = self.release_s()
        self.wait(release)
        start = self.now()
        result = work(self.cycle)
        end = self.now()
        overran = self.stats.record(release, start, end)
        self.last = (self.cycle, release, start, end, overran)
        self.cycle += 1
        return result


@contextlib.contextmanager
def without_gc_pauses() -> Iterator[None]:
    """No garbage-collector pauses inside a periodic loop: everything built so far is
    frozen out of the collector and automatic collection is off (a full collection of a
    process holding numba and cantools takes milliseconds); restored on exit. The loop
    must create no reference cycles."""
    gc_was_enabled = gc.isenabled()
    gc.collect()
    gc.freeze()
    gc.disable()
    try:
        yield
    finally:
        if gc_was_enabled:
            gc.enable()
        gc.unfreeze()


def request_fifo_priority(priority: int, pid: int = 0) -> str:
    """Ask for SCHED_FIFO ``priority`` (1..99) for ``pid`` (0 = this process).

    Threads created afterwards inherit the policy. Returns what was granted, e.g.
    ``"SCHED_FIFO 50"`` or ``"SCHED_OTHER (SCHED_FIFO refused: ...)"``; never raises
    (without CAP_SYS_NICE the process keeps the normal scheduler).
    """
    import os

    if priority <= 0:
        return "SCHED_OTHER"
    if not hasattr(os, "sched_setscheduler"):
        return "SCHED_OTHER (no sched_setscheduler on this platform)"
    try:
        os.sched_setscheduler(pid, os.SCHED_FIFO, os.sched_param(min(99, priority)))
    except OSError as err:
        return f"SCHED_OTHER (SCHED_FIFO refused: {err.strerror})"
    return f"SCHED_FIFO {min(99, priority)}"
