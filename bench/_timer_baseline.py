"""The realtime control of `emb-hil bench hil`: a 1 kHz task with no bus.

``python -m bench._timer_baseline --cycles N --rt-priority P --spin S
[--work-s W]`` runs :class:`hil.timing.clock.RealtimeClock` with the same waiter as a realtime
node (sleep, then busy-wait the last ``S`` seconds), the same SCHED_FIFO request, the
same garbage-collector settings and the same overrun diagnosis
(:class:`hil.timing.diagnosis.CycleDiagnosis`), for ``N`` cycles, and prints its timing
summary as JSON. Each cycle's work is :func:`fixed_work`: a pure-Python computation of
a fixed number of steps, calibrated before the run to take about ``W`` s of CPU on this
thread (``W`` = 0: no work, the bare timer, still with the diagnosis's readings).
The computation makes no system call and touches no bus (the diagnosis reads the
thread's CPU clock and run-queue wait around it, as in a node), so whatever this task
shows, late wake-ups, or its fixed work charged far more CPU than it takes, is what the
machine itself (a shared VM's scheduler, its host, other tenants) does to a 1 ms task in
that minute; the ECU's figures beside it are the HIL's. The machine's own speed varies
too: the same calibrated work can take a different CPU time from one minute to the next
(the summary's work CPU per cycle, p50 / p99 / max, shows it).
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable

from hil.cli import OneLineErrorParser
from hil.timing.clock import RealtimeClock, RunQueueWait, request_fifo_priority, without_gc_pauses
from hil.timing.diagnosis import CycleDiagnosis, diagnosed_sleep_then_spin

_CALIBRATION_STEPS = 2000  # steps per calibration trial
_CALIBRATION_TRIALS = 21


def fixed_work(steps: int) -> int:
    """``steps`` steps of integer arithmetic: the same instructions every call, no
    system call, no allocation kept."""
    acc = 0
    for i in range(steps):
        acc += i * i
    return acc


def calibrate(work_s: float) -> int:
    """Steps of :func:`fixed_work` that take about ``work_s`` of this thread's CPU:
    the fastest of ``_CALIBRATION_TRIALS`` trials at the current count (the undisturbed
    cost; a median would follow the shared machine's momentary load and give a different
    count from run to run), rescaled, three times over (the first trials also warm the
    interpreter up); 0 for ``work_s`` <= 0."""
    if work_s <= 0:
        return 0
    steps = _CALIBRATION_STEPS
    for _ in range(3):
        trials = []
        for _ in range(_CALIBRATION_TRIALS):
            c0 = time.thread_time()
            fixed_work(steps)
            trials.append(time.thread_time() - c0)
        steps = max(1, round(steps * work_s / max(min(trials), 1e-9)))
    return steps


def run_diagnosed(cycles: int, diagnosis: CycleDiagnosis, body: Callable[[], object],
                  period_s: float = 1e-3) -> RealtimeClock:
    """Run ``body`` as the work of ``cycles`` cycles of a 1 kHz task on ``diagnosis``'s
    clock and waiter (hil.timing.diagnosis), with the realtime nodes' garbage-collector
    settings; returns the clock (its stats and missed releases)."""

    def work(_cycle: int) -> None:
        diagnosis.work_started()
        body()
        diagnosis.work_ended()

    clock = RealtimeClock(period_s, now=diagnosis.now, wait=diagnosed_sleep_then_spin(diagnosis),
                          skip_missed=True)
    with without_gc_pauses():
        clock.start(diagnosis.now() + 0.01)
        diagnosis.begin()
        while clock.cycle < cycles:
            clock.run_cycle(work)
            diagnosis.after_cycle(clock)
    return clock


def measure(cycles: int, rt_priority: int, spin_s: float, work_s: float = 0.0,
            period_s: float = 1e-3) -> dict:
    """``cycles`` cycles of the control task; its timing summary, overrun diagnosis and
    work CPU per cycle (see the module docstring)."""
    scheduler = request_fifo_priority(rt_priority)
    steps = calibrate(work_s)
    run_queue_wait = RunQueueWait()
    diagnosis = CycleDiagnosis(spin_s, time.perf_counter, time.thread_time, run_queue_wait)
    try:
        clock = run_diagnosed(cycles, diagnosis, lambda: fixed_work(steps), period_s)
    finally:
        run_queue_wait.close()
    return {**clock.stats.summary(), "missed_releases": clock.missed_releases,
            "scheduler": scheduler, "work_s": work_s, "work_steps": steps,
            **diagnosis.summary()}


def _seconds(text: str) -> float:
    value = float(text)
    if not 0.0 <= value < 1e-3:
        raise argparse.ArgumentTypeError(f"{text}: must be in [0, 0.001) s")
    return value


def main() -> None:
    parser = OneLineErrorParser(prog="bench._timer_baseline", description=__doc__)
    parser.add_argument("--cycles", type=int, required=True)
    parser.add_argument("--rt-priority", type=int, default=0)
    parser.add_argument("--spin", type=float, default=3e-4)
    parser.add_argument("--work-s", type=_seconds, default=0.0,
                        help="CPU time of each cycle's fixed work, s (0 = a bare timer)")
    args = parser.parse_args()
    print(json.dumps(measure(args.cycles, args.rt_priority, args.spin, args.work_s)))


if __name__ == "__main__":
    main()
