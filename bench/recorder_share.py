"""Benchmark: what the recorder costs a lockstep cycle.

Usage: python -m bench.recorder_share [--cycles N] [--rounds R] [--placement P]
                                           [--nodes real|null]

Starts the three nodes as `emb-hil node` processes on a fresh emb-mesh directory,
placed and waiting as `emb-hil run --placement P` places them (hil.timing.placement; default
``split``: corner and ECU on a CPU each, busy-polling), and times ``--cycles`` lockstep
cycles (scenario ``sine``, from the go signal until the corner process has exited, the
same end for every way) with this process on the recorder's CPUs as the recorder in one
of three ways, ``--rounds`` times each, interleaved:

* ``block``: receives with a timeout (woken by every frame), as `emb-hil run` does
  with ``--placement none``;
* ``nap``: polls, and sleeps hil.timing.placement.RECORDER_NAP_S (2 ms) whenever nothing is
  waiting (never woken by a frame), as `emb-hil run` does in a placed run (``split``,
  ``pair``);
* ``none``: not on the bus at all.

With ``--nodes null`` the nodes are the null nodes (bench.nodes.null: the same frames,
no work), so the figures split the loop's floor into the recorder's share and the
rest. Prints ms per cycle for each. Needs two CPUs; only unix sockets in a temporary
directory; every wait is bounded (60 s per round).
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import can

import hil.bus.mesh  # noqa: F401 - registers the emb-mesh interface
from hil.nodes.monitor import ID_VOLTAGE
from hil.timing.placement import MONITOR, RECORDER_NAP_S, Plan, cpus_argv, lockstep_spin, plan_for
from hil.run.recorder import recorder_recv

ROUND_LIMIT_S = 60.0


def one_round(mode: str, cycles: int, plan: Plan, prefix: str = "") -> float:
    """ms per lockstep cycle with the recorder in ``mode``, the nodes placed by ``plan``
    (``prefix`` "null-": the null nodes)."""
    work = Path(tempfile.mkdtemp(prefix="emb-hil-recorder-"))
    mesh, go = work / "mesh", work / "go"
    procs: list[subprocess.Popen] = []
    bus = None
    own_cpus = os.sched_getaffinity(0)  # the children must not inherit one CPU alone
    roles = ("plant", "ecu", "vcu")
    spin = lockstep_spin(plan)
    try:
        for role in roles:
            cmd = [sys.executable, "-m", "hil.nodes.main", prefix + role, "--mode", "lockstep",
                   "--scenario", "sine", "--duration", repr(cycles * 1e-3), "--bus", "emb-mesh",
                   "--channel", str(mesh), "--ready-file", str(work / f"{role}.ready"),
                   "--go-file", str(go), "--cpus", cpus_argv(plan[role]),
                   "--lockstep-spin", repr(spin.get(role, 0.0)), "--max-wall", repr(ROUND_LIMIT_S)]
            if role == "plant":
                cmd.append("--exit-when-finished")
            procs.append(subprocess.Popen(cmd, stdout=subprocess.DEVNULL))
        if mode != "none":
            bus = can.Bus(interface="emb-mesh", channel=str(mesh))
        limit = time.monotonic() + ROUND_LIMIT_S
        while not all((work / f"{r}.ready").exists() for r in roles):
            if time.monotonic() > limit or any(p.poll() is not None for p in procs):
                raise RuntimeError("a node did not start")
            time.sleep(0.01)
        os.sched_setaffinity(0, plan[MONITOR])
        time.sleep(0.2)
        t0 = time.perf_counter()
        go.write_text(repr(t0))
        voltages = 0
        while mode != "none" and voltages < cycles and time.monotonic() < limit:
            msg = recorder_recv(bus, RECORDER_NAP_S if mode == "nap" else 0.0)
            if msg is None:
                continue
            voltages += msg.arbitration_id == ID_VOLTAGE
        if mode != "none" and voltages < cycles:
            raise RuntimeError(f"recorder {mode}: {voltages} of {cycles} cycles within "
                               f"{ROUND_LIMIT_S:.0f} s")
        if procs[0].wait(timeout=max(1.0, limit - time.monotonic())) != 0:
            raise RuntimeError(f"recorder {mode}: the corner exited with {procs[0].returncode}")
        return (time.perf_counter() - t0) / cycles * 1e3
    finally:
        try:
            for p in procs:
                if p.poll() is None:
                    p.terminate()
            for p in procs:
                try:
                    p.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait()
        finally:
            if bus is not None:
                bus.shutdown()
            os.sched_setaffinity(0, own_cpus)
            shutil.rmtree(work, ignore_errors=True)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cycles", type=int, default=5000)
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--placement", choices=("split", "pair"), default="split",
                        help="how the nodes are placed and wait (hil.timing.placement; default split)")
    parser.add_argument("--nodes", choices=("real", "null"), default="real",
                        help="the real nodes (default) or the null ones (bench.nodes.null)")
    args = parser.parse_args(argv)
    if not 100 <= args.cycles <= 100_000 or not 1 <= args.rounds <= 10:
        print("bench_recorder_share: error: --cycles must be in [100, 100000], --rounds in "
              "[1, 10]", file=sys.stderr)
        return 2
    plan = plan_for(args.placement, "lockstep")
    if not plan:
        print("bench_recorder_share: error: needs two CPUs", file=sys.stderr)
        return 2
    results: dict[str, list[float]] = {"block": [], "nap": [], "none": []}
    try:
        for _ in range(args.rounds):
            for mode in results:
                results[mode].append(one_round(mode, args.cycles, plan,
                                               "null-" if args.nodes == "null" else ""))
    except (RuntimeError, subprocess.TimeoutExpired) as err:
        print(f"bench_recorder_share: failed: {err}", file=sys.stderr)
        return 1
    placed = ", ".join(f"{role} {cpus_argv(cpus)}" for role, cpus in plan.items())
    print(f"{args.nodes} nodes, placement {args.placement} ({placed}; busy-polling: "
          f"{', '.join(lockstep_spin(plan)) or 'nobody'})")
    for mode, ms in results.items():
        print(f"recorder {mode:<5}: " + ", ".join(f"{m:.4f}" for m in ms) + " ms per cycle")
    return 0


if __name__ == "__main__":
    sys.exit(main())
