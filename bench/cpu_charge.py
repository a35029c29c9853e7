"""Benchmark: how often does the machine it runs on charge a fixed computation far more
CPU than it takes, and do system calls or cross-CPU wake-ups in the work change that?

Usage: python -m bench.cpu_charge [--cycles N] [--rounds R] [--rt-priority P]

A 1 kHz task pinned to this process's first CPU (the realtime nodes' waiter: sleep, busy-wait the last
0.3 ms; SCHED_FIFO ``--rt-priority`` where allowed) runs, each cycle, the control
task's fixed computation (bench._timer_baseline, calibrated to 0.075 ms) plus:

* ``compute``: nothing more;
* ``syscalls``: 4 x (thread CPU clock + a schedstat pread), what the overrun diagnosis reads;
* ``wakeups``: 3 writes of 24 bytes to a unix socket whose reader blocks in ``select``
  on the second CPU (what the ECU's sends do to the nodes and the recorder).

``--rounds`` rounds of ``--cycles`` cycles each, interleaved; per variant it prints the
work's CPU p50 / max and the cycles whose work took more than 0.25 ms of CPU, and the
overruns. Only a socketpair; bounded by ``--cycles``.
"""

from __future__ import annotations

import argparse
import json
import os
import select
import socket
import subprocess
import sys
import time

VARIANTS = ("compute", "syscalls", "wakeups")


def _reader(sock: socket.socket, cpu: int) -> None:  # the child: read until the writer leaves
    try:
        os.sched_setaffinity(0, {cpu})
        while True:
            ready, _, _ = select.select([sock], [], [], 1.0)
            if ready and not sock.recv(65536):
                return
    finally:
        os._exit(0)


def measure(variant: str, cycles: int, rt_priority: int) -> dict:
    from bench._timer_baseline import calibrate
    from hil.timing.clock import request_fifo_priority

    first, second = sorted(os.sched_getaffinity(0))[:2]
    writer = child = None
    if variant == "wakeups":
        writer, reader = socket.socketpair(socket.AF_UNIX, socket.SOCK_STREAM)
        child = os.fork()
        if child == 0:
            writer.close()
            _reader(reader, second)
        reader.close()
    schedstat = None
    try:
        os.sched_setaffinity(0, {first})
        scheduler = request_fifo_priority(rt_priority)
        steps = calibrate(7.5e-5)
        schedstat = os.open("/proc/thread-self/schedstat", os.O_RDONLY)
        return _run(variant, cycles, scheduler, steps, schedstat, writer)
    finally:
        if schedstat is not None:
            os.close(schedstat)
        if writer is not None:
            writer.close()
            os.waitpid(child, 0)  # type: ignore[arg-type]


def _run(variant: str, cycles: int, scheduler: str, steps: int, schedstat: int,
         writer: socket.socket | None) -> dict:
    from bench._timer_baseline import fixed_work, run_diagnosed
    from hil.timing.diagnosis import CycleDiagnosis

    record = b"x" * 24
    # the work's CPU per cycle as the nodes' summaries count it (no run-queue readings)
    diagnosis = CycleDiagnosis(3e-4, time.perf_counter, time.thread_time)

    def work() -> None:
        fixed_work(steps)
        if variant == "syscalls":
            for _ in range(4):
                time.thread_time()
                os.pread(schedstat, 96, 0)
        elif variant == "wakeups":
            for _ in range(3):
                writer.send(record)  # type: ignore[union-attr]

    clock = run_diagnosed(cycles, diagnosis, work)
    return {"variant": variant, "scheduler": scheduler, "steps": steps,
            "overruns": clock.stats.overruns, **diagnosis.summary()}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cycles", type=int, default=60_000)
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--rt-priority", type=int, default=50)
    parser.add_argument("--variant", choices=VARIANTS, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if not 100 <= args.cycles <= 600_000 or not 1 <= args.rounds <= 10:
        print("bench_cpu_charge: error: --cycles must be in [100, 600000], --rounds in [1, 10]",
              file=sys.stderr)
        return 2
    if len(os.sched_getaffinity(0)) < 2:
        print("bench_cpu_charge: error: needs two CPUs", file=sys.stderr)
        return 2
    if args.variant:  # one variant in a fresh process (its own priority and CPU)
        print(json.dumps(measure(args.variant, args.cycles, args.rt_priority)))
        return 0
    for _ in range(args.rounds):
        for variant in VARIANTS:
            try:
                done = subprocess.run(
                    [sys.executable, __file__, "--variant", variant, "--cycles",
                     str(args.cycles), "--rt-priority", str(args.rt_priority)],
                    capture_output=True, text=True, timeout=args.cycles * 3e-3 + 60, check=True)
            except (subprocess.CalledProcessError, subprocess.TimeoutExpired) as err:
                print(f"bench_cpu_charge: {variant} failed: {' '.join(str(err).split())}",
                      file=sys.stderr)
                return 1
            r = json.loads(done.stdout)
            print(f"{variant:<8} work CPU p50 {r['work_cpu_p50_ms']:.3f} max "
                  f"{r['work_cpu_max_ms']:.3f} ms, {r['work_cpu_cycles_over']} cycles > "
                  f"{r['work_cpu_over_ms']:.2f} ms, overruns {r['overruns']} ({r['scheduler']})",
                  flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
