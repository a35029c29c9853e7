"""The bare round trip of `emb-hil bench hil`: the baseline a lockstep cycle is judged by.

:func:`bare_round_trip` times PING/PONG round trips between this process and an echo
node process (:mod:`bench.nodes.echo`) over one bus, optionally with extra listening
clients and with both ends placed and waiting as a lockstep run's corner and ECU; the
figures are in ms.
"""

from __future__ import annotations

import statistics
import tempfile
import threading
import time
from pathlib import Path

from bench.nodes.echo import measure_round_trips
from hil.bus.selection import BusSpec, bus_gone_errors, close_bus, open_bus
from hil.nodes.factory import NodeOptions
from hil.process.supervisor import Supervisor
from hil.run.hosts import ProcessNodes
from hil.timing.placement import cpus_argv, pinned


def _rtt_stats(rtts: list[float]) -> dict[str, float]:
    s = sorted(rtts)
    return {
        "count": len(s),
        "median_ms": statistics.median(s) * 1e3,
        "mean_ms": statistics.fmean(s) * 1e3,
        "p99_ms": s[min(len(s) - 1, int(0.99 * len(s)))] * 1e3,
        "max_ms": s[-1] * 1e3,
    }


def mean_median(before: dict, after: dict) -> float:
    """The mean of the round-trip medians before and after the loop (ms)."""
    return statistics.fmean([before["median_ms"], after["median_ms"]])


def _drain(bus, stop: threading.Event) -> None:  # noqa: ANN001
    while not stop.is_set():
        try:
            bus.recv(0.05)
        except bus_gone_errors():
            return


def bare_round_trip(spec: BusSpec, supervisor: Supervisor, workdir: Path, pings: int,
                    listeners: int = 0, cpus: frozenset[int] | None = None,
                    echo_cpus: frozenset[int] | None = None, spin_s: float = 0.0) -> dict:
    """Round trips between this process and an echo node process over ``spec``;
    ``listeners`` extra clients (threads here) receive every frame meanwhile, as the
    monitor, VCU and the other node do during a run; ``cpus``: this thread runs there,
    ``echo_cpus`` (default: ``cpus``) the echo process; ``spin_s``: both ends busy-poll
    that long for each frame before blocking (as a lockstep run places its corner and
    ECU and lets them wait)."""
    echo_cpus = echo_cpus or cpus
    sub = Path(tempfile.mkdtemp(prefix="echo-", dir=workdir))  # fresh ready/go files
    echo = ProcessNodes(supervisor, spec, "lockstep", NodeOptions(), sub, roles=("echo",),
                        placement={"echo": echo_cpus} if echo_cpus else None,
                        spin_s={"echo": spin_s})
    echo.start()
    bus = None
    stop = threading.Event()
    extra = [open_bus(spec) for _ in range(listeners)]
    threads = [threading.Thread(target=_drain, args=(b, stop), daemon=True) for b in extra]
    for t in threads:
        t.start()
    try:
        echo.wait_ready()
        bus = open_bus(spec, can_filters=[{"can_id": 0x7E8, "can_mask": 0x7FF, "extended": False}])
        echo.go(time.perf_counter())
        with pinned(cpus):
            measure_round_trips(bus, min(200, pings), spin_s=spin_s)  # warm-up
            rtts = measure_round_trips(bus, pings, spin_s=spin_s)
    finally:
        stop.set()
        for t in threads:
            t.join(1.0)
        for b in extra:
            close_bus(b)
        close_bus(bus)
        echo_stats = echo.stop().get("echo", {})
    if len(rtts) < pings:
        raise RuntimeError(f"bare round trip: only {len(rtts)} of {pings} PONGs came back")
    return {**_rtt_stats(rtts), "clients": 2 + listeners,
            "cpus": cpus_argv(cpus) if cpus else "any",
            "echo_cpus": echo_stats.get("cpus"), "spin_s": spin_s,
            "echo_spin_s": echo_stats.get("lockstep_spin_s")}  # the echo's own stats
