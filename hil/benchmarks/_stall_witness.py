"""Stall witnesses for `emb-hil bench hil` realtime: which overruns did the machine cause?

``python -m hil.benchmarks._stall_witness --cpu N --duration S --rt-priority P`` pins
itself to CPU ``N``, asks for SCHED_FIFO ``P`` (the bench uses the nodes' priority + 10,
so no node can hold it off) and wakes on a ``--period`` grid (default 0.5 ms) doing no
work. A wake-up later than ``--threshold`` (default 0.3 ms) means that CPU could not run
even the machine's highest-priority task: the kernel or the hypervisor (a shared VM's
vCPU descheduled by its host) held it. Each such stall is printed, as JSON, as
``[start_s, length_s]`` on ``time.perf_counter`` (CLOCK_MONOTONIC, shared by the
processes of the machine, as the nodes' overrun release times), where ``start_s`` is the
first grid time the witness missed: the CPU was unavailable from at most one period
before it until it woke.

:func:`overruns_in_stalls` matches a task's overrun release times against the stalls.
The witness is bounded (``--duration``) and stops by itself.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from collections.abc import Callable, Sequence

from hil.clock import request_fifo_priority, without_gc_pauses

DEFAULT_PERIOD_S = 5e-4
DEFAULT_THRESHOLD_S = 3e-4
MAX_STALLS = 10_000  # kept (the count is always complete)


def watch(duration_s: float, period_s: float = DEFAULT_PERIOD_S,
          threshold_s: float = DEFAULT_THRESHOLD_S, *,
          now: Callable[[], float] = time.perf_counter,
          sleep: Callable[[float], None] = time.sleep) -> dict:
    """Sleep to a ``period_s`` grid for ``duration_s``; return the late wake-ups
    (``now``/``sleep``: the clock, injectable for tests)."""
    stalls: list[list[float]] = []
    count = wakes = 0
    worst_s = 0.0
    with without_gc_pauses():
        sleep(0.01)  # settle: the first wake-up after the set-up is not the machine's
        t0 = now()
        k = 1
        last = int(round(duration_s / period_s))  # grid times 1..last
        while k <= last:
            release = t0 + k * period_s
            remaining = release - now()
            if remaining > 0:
                sleep(remaining)
            woke = now()
            wakes += 1
            late = woke - release
            worst_s = max(worst_s, late)
            if late > threshold_s:
                count += 1
                if len(stalls) < MAX_STALLS:
                    stalls.append([release, late])
            # the next grid time still ahead (missed ones are inside this stall)
            k = max(k + 1, int((woke - t0) // period_s) + 1)
    return {"start_s": t0, "duration_s": duration_s, "period_s": period_s,
            "threshold_s": threshold_s, "wakes": wakes, "stall_count": count,
            "worst_late_s": worst_s, "stalls": stalls}


def overruns_in_stalls(releases_s: Sequence[float], stalls: Sequence[Sequence[float]],
                       period_s: float, witness_period_s: float = DEFAULT_PERIOD_S) -> list[bool]:
    """Per overrun release time: did a witness stall overlap that cycle?

    An overrun of the cycle released at ``r`` (its work ended after ``r + period_s``)
    needs the task held off within ``[r - period_s, r + period_s]`` (its wait before the
    release, or its work). A stall ``[start, length]`` covers at least
    ``[start, start + length]`` and at most one witness period more before ``start``.
    """
    out = []
    for r in releases_s:
        lo, hi = r - period_s, r + period_s
        out.append(any(s - witness_period_s <= hi and s + length >= lo for s, length in stalls))
    return out


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--cpu", type=int, required=True)
    parser.add_argument("--duration", type=float, required=True, metavar="S")
    parser.add_argument("--rt-priority", type=int, default=0)
    parser.add_argument("--period", type=float, default=DEFAULT_PERIOD_S, metavar="S")
    parser.add_argument("--threshold", type=float, default=DEFAULT_THRESHOLD_S, metavar="S")
    args = parser.parse_args(argv)
    os.sched_setaffinity(0, {args.cpu})
    scheduler = request_fifo_priority(args.rt_priority)
    result = watch(args.duration, args.period, args.threshold)
    print(json.dumps({"cpu": args.cpu, "scheduler": scheduler, **result}))


if __name__ == "__main__":
    main()
