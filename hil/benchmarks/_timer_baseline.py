"""The realtime baseline of `emb-hil bench hil`: a bare 1 kHz task, no bus, no work.

``python -m hil.benchmarks._timer_baseline --cycles N --rt-priority P --spin S`` runs
:class:`hil.clock.RealtimeClock` with the same waiter (sleep, then busy-wait the last
``S`` seconds), the same SCHED_FIFO request and the same garbage-collector settings as
a realtime node, for ``N`` cycles of nothing, and prints its timing summary as JSON.
What this task shows is what the machine itself does to a 1 ms task in that minute
(a shared VM's scheduler, other tenants); the ECU's figures beside it are the HIL's.
"""

from __future__ import annotations

import argparse
import json
import time

from hil.clock import RealtimeClock, request_fifo_priority, sleep_then_spin, without_gc_pauses


def measure(cycles: int, rt_priority: int, spin_s: float, period_s: float = 1e-3) -> dict:
    scheduler = request_fifo_priority(rt_priority)
    clock = RealtimeClock(period_s, wait=sleep_then_spin(time.perf_counter, spin_s),
                          skip_missed=True)
    with without_gc_pauses():
        clock.start(time.perf_counter() + 0.01)
        while clock.cycle < cycles:
            clock.run_cycle(lambda _k: None)
    return {**clock.stats.summary(), "missed_releases": clock.missed_releases,
            "scheduler": scheduler}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--cycles", type=int, required=True)
    parser.add_argument("--rt-priority", type=int, default=0)
    parser.add_argument("--spin", type=float, default=3e-4)
    args = parser.parse_args()
    print(json.dumps(measure(args.cycles, args.rt_priority, args.spin)))


if __name__ == "__main__":
    main()
