"""Stall witnesses for `emb-hil bench hil` realtime: which overruns did the machine cause?

``python -m bench._stall_witness --cpu N --duration S --rt-priority P`` pins
itself to CPU ``N``, asks for SCHED_FIFO ``P`` (the bench uses the nodes' priority + 10,
so no node can hold it off) and wakes on a ``--period`` grid (default 0.4871 ms: not a
divisor of the nodes' 1 ms, so the two grids do not stay in phase), doing nothing else.
It is not free: every wake-up costs CPU, and a task watched by witnesses, even the
bare 1 kHz timer, can overrun more often than without them (`emb-hil bench hil` with
and without ``--witness`` shows the difference). So a witness shows that and when the
machine stalls a top-priority task, but the overruns it accounts for may be partly its
own doing; `bench hil` runs it only with ``--witness``. A wake-up later than
``--threshold`` (default 0.3 ms) means that CPU could not run even the machine's
highest-priority task: the kernel or the hypervisor (a shared VM's vCPU descheduled by
its host) held it. Each such stall is printed, as JSON, as ``[start_s, length_s]`` on
``time.perf_counter`` (CLOCK_MONOTONIC, shared by the processes of the machine, as the
nodes' overrun release times), where ``start_s`` is the first grid time the witness
missed: the CPU was unavailable from at most one period before it until it woke.

In the bench: :class:`Witnesses` runs one witness per CPU around a measurement,
:func:`account` matches a task's overrun release times against their stalls. Only
SCHED_FIFO witnesses are evidence (a SCHED_OTHER one is late whenever any process
runs). Every witness is bounded (``--duration``) and stops by itself.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager

from hil.timing.clock import request_fifo_priority, without_gc_pauses

DEFAULT_PERIOD_S = 4.871e-4
DEFAULT_THRESHOLD_S = 3e-4
MAX_STALLS = 10_000  # kept (the count is always complete)
PRIORITY_BOOST = 10  # above every node, so only the kernel or the host can hold it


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

    The cycle released at ``r`` overran when its work ended after ``r + period_s``: the
    task was held off within ``[r, r + period_s]``. A stall ``[start, length]`` covers
    at least ``[start, start + length]`` and at most one witness period more before
    ``start``.
    """
    return [any(s - witness_period_s <= r + period_s and s + length >= r for s, length in stalls)
            for r in releases_s]


def chance_per_overrun(reports: Sequence[dict], period_s: float) -> float:
    """The probability that a release taken at random matches a stall: the stalls'
    matching windows (``period_s`` + a witness period + the stall) over the time watched."""
    return sum((period_s + w["period_s"] + length) / w["duration_s"]
               for w in reports for _, length in w["stalls"])


def account(timing: dict, reports: Sequence[dict] | None, period_s: float) -> dict:
    """How many of a task's logged overruns (``timing["overrun_releases_s"]``) a
    SCHED_FIFO witness saw inside a machine stall; releases outside the time the
    witnesses watched are ``not_covered``. Without real-time witnesses: not attributable."""
    releases = list(timing.get("overrun_releases_s", []))
    if not reports:
        return {"attributable": False, "why": "no witnesses", "logged": len(releases)}
    if not all(w["scheduler"].startswith("SCHED_FIFO") for w in reports):
        return {"attributable": False, "why": "witnesses not SCHED_FIFO (late whenever any "
                "process runs): stalls not attributable", "logged": len(releases)}
    start = max(w["start_s"] for w in reports)
    end = min(w["start_s"] + w["duration_s"] for w in reports)
    covered = [r for r in releases if start <= r <= end]
    stalls = [st for w in reports for st in w["stalls"]]
    witness_period = max(w["period_s"] for w in reports)
    return {"attributable": True, "logged": len(releases),
            "not_covered": len(releases) - len(covered),
            "in_a_machine_stall": sum(overruns_in_stalls(covered, stalls, period_s, witness_period)),
            "chance_per_overrun": chance_per_overrun(reports, period_s)}


def stall_summary(reports: Sequence[dict]) -> list[dict]:
    """Per witness: its CPU, scheduler, stall count and rate (1/s), worst lateness (ms),
    the time it watched (s, on the shared monotonic clock) and its stalls."""
    return [{"cpu": w["cpu"], "scheduler": w["scheduler"], "count": w["stall_count"],
             "per_s": w["stall_count"] / w["duration_s"], "worst_ms": w["worst_late_s"] * 1e3,
             "start_s": w["start_s"], "duration_s": w["duration_s"], "stalls": w["stalls"]}
            for w in reports]


def stall_text(stalls: Sequence[dict]) -> str:
    """One line of :func:`stall_summary` for the terminal."""
    return ", ".join(f"CPU {m['cpu']} {m['count']} ({m['per_s']:.1f}/s, worst {m['worst_ms']:.2f} ms)"
                     for m in stalls)


class Witnesses:
    """One witness process per CPU in ``cpus`` for ``duration_s``; :meth:`collect` waits
    for their reports and never raises (a failed witness must not cost the measurement
    it accompanies); :meth:`stop` kills what still runs."""

    def __init__(self, duration_s: float, rt_priority: int, cpus: Sequence[int]) -> None:
        prio = min(99, rt_priority + PRIORITY_BOOST) if rt_priority > 0 else 0
        self.duration_s = duration_s
        self.error: str | None = None
        self.procs = [
            subprocess.Popen(
                [sys.executable, "-m", "bench._stall_witness", "--cpu", str(cpu),
                 "--duration", repr(duration_s), "--rt-priority", str(prio)],
                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            for cpu in cpus
        ]

    def collect(self) -> list[dict]:
        reports = []
        for proc in self.procs:
            try:
                out, err = proc.communicate(timeout=self.duration_s + 30)
            except subprocess.TimeoutExpired:
                proc.kill()
                out, err = proc.communicate()
            try:
                if proc.returncode != 0:
                    raise ValueError(err.strip()[-300:] or f"exit code {proc.returncode}")
                reports.append(json.loads(out))
            except ValueError as problem:
                self.error = f"stall witness failed: {problem}"
                return []
        return reports

    def stop(self) -> None:
        for proc in self.procs:
            if proc.poll() is None:
                proc.kill()
                proc.wait()


@contextmanager
def witnessed(enabled: bool, duration_s: float, rt_priority: int,
              cpus: Sequence[int]) -> Iterator[Witnesses | None]:
    """Witnesses (or None when not ``enabled``) for the block; killed on every exit path."""
    witnesses = Witnesses(duration_s, rt_priority, cpus) if enabled else None
    try:
        yield witnesses
    finally:
        if witnesses is not None:
            witnesses.stop()


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--cpu", type=int, required=True)
    parser.add_argument("--duration", type=float, required=True, metavar="S")
    parser.add_argument("--rt-priority", type=int, default=0)
    parser.add_argument("--period", type=float, default=DEFAULT_PERIOD_S, metavar="S")
    parser.add_argument("--threshold", type=float, default=DEFAULT_THRESHOLD_S, metavar="S")
    args = parser.parse_args(argv)
    try:
        os.sched_setaffinity(0, {args.cpu})
    except (OSError, ValueError) as err:
        print(f"stall witness: --cpu {args.cpu}: {err}", file=sys.stderr)
        return 2
    scheduler = request_fifo_priority(args.rt_priority)
    result = watch(args.duration, args.period, args.threshold)
    print(json.dumps({"cpu": args.cpu, "affinity": sorted(os.sched_getaffinity(0)),
                      "scheduler": scheduler, **result}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
