"""The moments of a realtime task's cycles, kept for the overrun diagnosis.

A 1 kHz task (a node's :class:`hil.nodes.base.NodeRunner`, or the bare control task of
``emb-hil bench hil``, :mod:`bench._timer_baseline`) tells a
:class:`CycleDiagnosis` where it is in its cycle:

* :meth:`waiting` when a wait for the next release begins, :meth:`sleeping` each time
  it blocks in that wait, :meth:`spinning` each time it busy-polls in it;
* :meth:`work_started` / :meth:`work_ended` around its work;
* :meth:`after_cycle` once :class:`hil.timing.clock.RealtimeClock` has recorded the cycle.

For the first :data:`hil.timing.clock.OVERRUN_LOG` cycles the clock counts as overruns it
keeps :func:`hil.timing.clock.overrun_cause` (where the time went), and for every cycle the
work's CPU time (``cpu_now``, this thread's; s), so that a task's ordinary work can be
told from a cycle charged far more CPU than that work takes. All readings are the
task's own clocks: ``now`` (wall, s), ``cpu_now`` (thread CPU, s) and ``run_queue_wait``
(s waited runnable, None where the kernel does not tell).
"""

from __future__ import annotations

import time
from array import array
from bisect import bisect_right
from collections.abc import Callable

from hil.timing.clock import (
    OVERRUN_LOG,
    Moment,
    RealtimeClock,
    Wait,
    count_causes,
    overrun_cause,
    percentile,
    sleep_then_spin,
)

#: a cycle whose work took more CPU than this is counted in ``work_cpu_cycles_over``
#: (the same threshold for every task: a quarter of the ECU's 1 ms period)
LONG_WORK_CPU_S = 0.25e-3


class CycleDiagnosis:
    """See the module docstring. ``spin_s``: how long before each release the task
    busy-polls instead of sleeping (s)."""

    def __init__(self, spin_s: float, now: Callable[[], float], cpu_now: Callable[[], float],
                 run_queue_wait: Callable[[], float | None] | None = None) -> None:
        self.spin_s = spin_s
        self.now = now
        self.cpu_now = cpu_now
        self.run_queue_wait = run_queue_wait
        self.causes: list[dict] = []  # the first OVERRUN_LOG overruns, diagnosed
        self.work_cpu_s = array("d")  # every cycle's work CPU time (s), 8 bytes a cycle
        self._spin_entry: Moment | None = None  # this cycle's busy-wait began
        self._sleep_wait: float | None = None  # run-queue wait when the last sleep began
        self._start: tuple[float, float | None] = (0.0, None)  # work began: CPU s, wait s
        self._end: tuple[float, float | None] = (0.0, None)  # work ended: CPU s, wait s
        self._prev_end: Moment | None = None  # the previous cycle ended

    def _waited(self) -> float | None:
        return self.run_queue_wait() if self.run_queue_wait is not None else None

    def begin(self) -> None:
        """The loop starts: its set-up is not the first cycle's."""
        self._prev_end = (self.now(), self.cpu_now(), self._waited())

    def waiting(self) -> None:
        """A wait for the next release begins (no sleep, no busy-poll yet)."""
        self._spin_entry = None
        self._sleep_wait = None

    def sleeping(self) -> None:
        """About to block (only the last sleep before the release matters)."""
        self._sleep_wait = self._waited()

    def spinning(self) -> None:
        """About to busy-poll (the first time in this wait is kept)."""
        if self._spin_entry is None:
            self._spin_entry = (self.now(), self.cpu_now(), self._waited())

    def work_started(self) -> None:
        self._start = (self.cpu_now(), self._waited())

    def work_ended(self) -> None:
        self._end = (self.cpu_now(), self._waited())  # just before the clock's end time

    def after_cycle(self, clock: RealtimeClock) -> None:
        """Keep where the cycle ended and its work's CPU; if the clock counted it as an
        overrun, where its time went."""
        if clock.last is None:
            return
        slot, release, start_s, end_s, overran = clock.last
        end = (end_s, *self._end)
        self.work_cpu_s.append(max(0.0, self._end[0] - self._start[0]))
        if overran and len(self.causes) < OVERRUN_LOG:
            self.causes.append({"cycle": slot, **overrun_cause(
                release, clock.period_s, self.spin_s, self._prev_end, self._spin_entry,
                (start_s, *self._start), end, self._sleep_wait)})
        self._prev_end = end

    def summary(self) -> dict:
        """Overrun causes (counts, and the diagnosed ones); the work's CPU per cycle:
        p50 / p99 / max (ms) and how many cycles took more than LONG_WORK_CPU_S."""
        cpu = sorted(self.work_cpu_s)
        return {
            "overrun_causes": count_causes(self.causes),
            "overruns_diagnosed": self.causes,
            "work_cpu_cycles": len(cpu),
            "work_cpu_p50_ms": percentile(cpu, 50) * 1e3,
            "work_cpu_p99_ms": percentile(cpu, 99) * 1e3,
            "work_cpu_max_ms": (cpu[-1] if cpu else 0.0) * 1e3,
            "work_cpu_over_ms": LONG_WORK_CPU_S * 1e3,
            "work_cpu_cycles_over": len(cpu) - bisect_right(cpu, LONG_WORK_CPU_S),
        }


def diagnosed_sleep_then_spin(diagnosis: CycleDiagnosis,
                              sleep: Callable[[float], None] = time.sleep) -> Wait:
    """:func:`hil.timing.clock.sleep_then_spin` on ``diagnosis``'s clock and spin, telling it
    when the task sleeps and when it busy-waits."""
    return sleep_then_spin(diagnosis.now, diagnosis.spin_s, sleep=sleep, observer=diagnosis)
