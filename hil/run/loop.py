"""`emb-hil run`: the three nodes over a CAN bus, recorded and summarised.

:func:`run_hil` owns the run's life cycle and its invariants:

1. the bus: without a channel, ``emb-mesh`` (default) gets a private directory and
   ``remote`` a python-can-remote server on 127.0.0.1 (a free port), both removed at
   the end (:mod:`hil.bus.managed`); any other :class:`hil.bus.selection.BusSpec` is used as is;
2. the nodes (corner/plant, ECU, VCU) start as separate processes
   (:class:`hil.run.hosts.ProcessNodes`) or, on ``--bus virtual``, as threads;
   lockstep places the processes on CPUs (``placement``, :mod:`hil.timing.placement`: by
   default the corner and the ECU get a CPU each and busy-poll for each other's
   frames, and this process, the recorder, naps instead of blocking on the bus);
3. this process joins the bus as a passive listener *before* the start signal:
   every frame goes to the logs (:class:`hil.logs.writer.CanLogs`) and the
   :class:`hil.nodes.monitor.BusMonitor` (counts, losses, E2E, trajectory);
4. the run ends when the ECU has sent the scenario's last voltage frame
   (``cycles`` frames; realtime also ends at a wall deadline), fails when a node
   dies (its exit code is reported; the others' reaction, such as the corner's driver
   watchdog, is recorded up to frames stamped ``AFTER_FAILURE_S`` after the death was
   noticed, however far the recorder lags the bus: :mod:`hil.run.recorder`), when
   lockstep stalls, or on SIGINT/SIGTERM;
5. on every exit path the nodes and the server are stopped (nothing left behind)
   and the log is closed; the summary is built from the monitor and node stats;
6. one run per bus: on an ``emb-mesh`` ``--channel`` the run first checks the
   directory and claims it (:func:`hil.bus.managed.claim_run_channel`: InputError, exit
   2, naming the live run that holds it, before any work); a contract identifier sent
   by two nodes (a second loop, a stray tester) is a bus conflict: the run fails
   (exit 1, ``RunResult.bus_conflicts`` and the error name it). The recorder's bus
   says who sent what when it can (``emb-mesh``: exactly, per connection,
   :meth:`hil.nodes.monitor.BusMonitor.check_senders`); other buses are not checked.

``--fault SPEC``: every node wraps its own bus in a fault injector (the node processes
in :func:`hil.nodes.main.run_node`, the ``--bus virtual`` threads here); the listener
is never wrapped, so the log shows the wire. Loss-type faults need ``--mode realtime``
(:func:`hil.nodes.factory.check_fault_mode`).

Realtime schedule: every node's cycle k is released at ``t0 + phase + k T`` on the
system-wide monotonic clock (``time.perf_counter``), t0 written into the go file:
the corner samples at phase 0, the ECU runs at T/2, the VCU at 0 (every 10 T). When
every frame crosses the bus in less than T/2, a realtime run carries exactly the
lockstep frames (the corner integrates [k T, (k+1) T) with the command of cycle k,
as in lockstep). A frame that takes longer reaches its receiver one cycle late; three
consecutive late ClampForce frames are an ECU sensor timeout (FAULT, by design).
The summary counts both (``receiver_checks``: timed-out cycles, valid frames) and
compares the run with the one-process closed loop (``metrics``).
"""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path


from hil.bus.selection import BusSpec, close_bus, open_bus
from hil.process.leftovers import pid_alive, sweep
from hil.bus.managed import ManagedBus, claim_run_channel, start_managed_bus
from hil.logs.writer import CanLogs
from hil.timing.clock import request_fifo_priority
from hil.nodes.factory import NodeOptions, check_fault_mode, wrap_node_bus
from hil.run.hosts import ProcessNodes, ThreadNodes
from hil.nodes.monitor import BusMonitor
from hil.timing.placement import (
    DEFAULT_PLACEMENT,
    MONITOR,
    Plan,
    cpus_argv,
    lockstep_spin,
    pinned,
    plan_for,
    recorder_nap,
)
from hil.process.signals import deferred_signals
from hil.process.supervisor import Interrupted, Supervisor, raise_on_signals
from hil.run.recorder import (
    DRAIN_MAX_S,
    QUIET_S,
    RunFailed,
    _record_reaction,
    _record_until,
    babbled_ids,
    bus_conflict,
    recorder_recv,
)


@dataclass(frozen=True)
class RunConfig:
    """What to run: scenario options for the nodes, mode, bus, outputs."""

    options: NodeOptions
    mode: str = "lockstep"
    bus: BusSpec = BusSpec()
    log_paths: tuple[Path, ...] = ()
    stall_timeout_s: float = 10.0
    progress: bool = True
    progress_every_s: float = 2.0
    placement: str = DEFAULT_PLACEMENT  # hil.timing.placement.PLACEMENTS

    def __post_init__(self) -> None:
        check_fault_mode(self.options, self.mode)  # InputError: loss faults in lockstep
        plan_for(self.placement, self.mode)  # InputError: unknown policy


@dataclass
class RunResult:
    """What a run produced; ``error`` is None when it completed."""

    monitor: BusMonitor
    node_stats: dict[str, dict]
    wall_s: float
    bus_description: str
    error: str | None = None
    exit_code: int = 0
    loop_wall_s: float = 0.0  # from the start signal to the last voltage frame
    phases_s: dict[str, float] | None = None  # start (server, nodes ready), stop
    # role -> CPUs (hil.timing.placement): the nodes' as planned, this process's as applied
    placement: dict[str, str] | None = None
    recorder_nap_s: float = 0.0  # > 0: this process napped instead of blocking (recorder_recv)
    # contract identifiers sent by two nodes (BusMonitor.check_senders): the run failed
    bus_conflicts: list[dict] | None = None


START_MARGIN_S = 0.1  # realtime: t0 of the schedules after the start signal
SERVER_PRIORITY_BOOST = 10  # SCHED_FIFO: the relay server runs above the nodes
SCHEDULE_GRACE_S = 0.5  # realtime with faults: wait this long past the last release


def _progress(cfg: RunConfig, done: int, total: int, t0: float) -> None:
    wall = time.perf_counter() - t0
    sim = done * cfg.options.period_s
    print(
        f"emb-hil run: {cfg.mode} {done}/{total} cycles  sim {sim:.2f} s  wall {wall:.1f} s",
        file=sys.stderr,
        flush=True,
    )


def _listen(
    cfg: RunConfig,
    mon_bus,
    monitor: BusMonitor,
    log: CanLogs,
    nodes: ProcessNodes | ThreadNodes,
    alive_check: Callable[[], str | None],
    nap_s: float = 0.0,
) -> None:
    """Record frames until the scenario's last voltage frame; raise RunFailed on trouble.
    ``nap_s``: see :func:`recorder_recv`. The loop's wall time ends when this process
    sees the last voltage frame: napping, up to one nap
    (hil.timing.placement.RECORDER_NAP_S) late."""
    total = cfg.options.cycles
    t0 = time.perf_counter()
    last_progress = next_check = t0
    last_count, last_change = -1, t0
    wall_limit = t0 + (
        cfg.options.duration_s * 3 + 30 if cfg.mode == "realtime" else cfg.options.max_wall_s
    )
    # realtime with --fault: ECU_VoltageCmd frames may be dropped on purpose, so the run
    # also ends when the schedule is over (last release + SCHEDULE_GRACE_S) and the
    # ECU has been silent for QUIET_S; the summary counts the frames that never came
    schedule_end = (
        t0 + START_MARGIN_S + cfg.options.duration_s + SCHEDULE_GRACE_S
        if cfg.mode == "realtime" and cfg.options.faults else None
    )
    while monitor.voltage_count < total:
        if (schedule_end is not None and time.perf_counter() > schedule_end
                and time.perf_counter() - last_change > QUIET_S):
            break
        msg = recorder_recv(mon_bus, nap_s)
        now = time.perf_counter()
        if msg is not None:
            log.write(msg)
            monitor.on_message(msg)
        if monitor.voltage_count != last_count:
            last_count, last_change = monitor.voltage_count, now
        if now < next_check:
            continue
        next_check = now + 0.1
        failed = nodes.failures()
        if failed:
            # the others' reaction to the loss (the corner's driver watchdog, the ECU's
            # sensor timeout: a few cycles) belongs in the log: record a little longer
            _record_reaction(mon_bus, log, monitor, time.time())
            raise RunFailed(nodes.describe(failed))
        problem = alive_check()
        if problem:
            raise RunFailed(problem)
        if now - last_change > cfg.stall_timeout_s:
            raise RunFailed(
                f"{cfg.mode} stalled: no ECU_VoltageCmd for {cfg.stall_timeout_s:.0f} s "
                f"after {monitor.voltage_count} of {total} cycles"
            )
        if now > wall_limit:
            raise RunFailed(f"run exceeded its wall-time limit at cycle {monitor.voltage_count}")
        if cfg.progress and now - last_progress >= cfg.progress_every_s:
            last_progress = now
            _progress(cfg, monitor.voltage_count, total, t0)
    # frames the nodes may still be sending (realtime: a late corner's last sensor
    # frames): record until the bus is quiet for QUIET_S, at most DRAIN_MAX_S
    _record_until(mon_bus, log, monitor, time.perf_counter() + DRAIN_MAX_S, quiet_s=QUIET_S)
    if cfg.progress:
        _progress(cfg, monitor.voltage_count, total, t0)


RUN_PREFIX = "emb-hil-run-"
RUN_PID_FILE = "run.pid"  # the emb-hil run process that owns a work directory


def _run_alive(workdir: Path) -> bool:
    """A run work directory is in use while its run process lives (or when it does not
    say which process it belongs to: not ours to judge)."""
    try:
        return pid_alive(int((workdir / RUN_PID_FILE).read_text()))
    except (OSError, ValueError):
        return True


def run_hil(cfg: RunConfig) -> RunResult:
    """Run the scenario over the bus; see the module docstring."""
    t_start = time.perf_counter()
    monitor = BusMonitor(cfg.options.period_s)
    node_stats: dict[str, dict] = {}
    plan: Plan = {}
    placement: dict[str, str] = {}
    nap_s = 0.0
    error: str | None = None
    code = 0
    loop_wall_s = 0.0
    phases: dict[str, float] = {}
    spec = cfg.bus
    # before any work: InputError for an unusable channel or one a live run drives
    claim = claim_run_channel(spec) or contextlib.nullcontext()
    injected = babbled_ids(cfg.options)
    sweep(RUN_PREFIX, _run_alive)  # work directories of runs killed with kill -9
    with claim, contextlib.ExitStack() as stack:
        with deferred_signals():  # the directory and its clean-up, together
            workdir = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix=RUN_PREFIX)))
        (workdir / RUN_PID_FILE).write_text(str(os.getpid()))
        supervisor = stack.enter_context(Supervisor(workdir))
        log = stack.enter_context(CanLogs(cfg.log_paths))
        stack.enter_context(raise_on_signals())
        nodes: ProcessNodes | ThreadNodes | None = None
        mon_bus = None
        server: ManagedBus | None = None
        try:
            if spec.needs_managed_bus:
                server = start_managed_bus(spec, supervisor)
                stack.callback(server.stop)  # on every exit path (see the finally below)
                spec = server.spec()
                if cfg.options.rt_priority > 0 and server.child:
                    # before any client connects (its per-client threads inherit it);
                    # above the nodes, so a spinning ECU never delays the relay
                    request_fifo_priority(cfg.options.rt_priority + SERVER_PRIORITY_BOOST,
                                          server.child.pid)
            if spec.in_process_only:
                if not spec.channel:
                    spec = spec.with_channel(f"emb_hil_{id(cfg)}")
                nodes = ThreadNodes(spec, cfg.mode, cfg.options)
            else:
                plan = plan_for(cfg.placement, cfg.mode, relayed=spec.relayed)
                placement = {role: cpus_argv(cpus) for role, cpus in plan.items()}
                nodes = ProcessNodes(supervisor, spec, cfg.mode, cfg.options, workdir,
                                     placement=plan,
                                     spin_s=lockstep_spin(plan, cfg.options.rt_priority))
            mon_bus = open_bus(spec)  # the analyser's view: the wire, never wrapped
            nodes.start()
            if isinstance(nodes, ThreadNodes):
                # --fault: the in-process nodes wrap their buses as the node processes
                # do (hil.nodes.main.run_node); their threads wait for go() until here
                for role, runner in nodes.runners.items():
                    runner.bus = wrap_node_bus(runner.bus, cfg.options, role,
                                               getattr(runner.node, "clock_ids", ()))
            nodes.wait_ready()

            def alive_check() -> str | None:
                if server is not None and not server.alive():
                    code_s = server.child.poll() if server.child else None
                    return f"bus server died (exit code {code_s})"
                return bus_conflict(mon_bus, monitor, injected)

            t_go = time.perf_counter()
            phases["start_s"] = t_go - t_start
            # realtime schedules start a little later, so every node sees the go first
            t0 = t_go + (START_MARGIN_S if cfg.mode == "realtime" else 0.0)
            # the recorder's own CPUs from here on (every child has started: none
            # inherits them), restored when the run ends
            applied = stack.enter_context(pinned(plan.get(MONITOR)))
            if MONITOR in placement:
                placement[MONITOR] = applied  # what pinning gave ("any (...)" if refused)
            nodes.go(t0)
            nap_s = recorder_nap(plan)
            _listen(cfg, mon_bus, monitor, log, nodes, alive_check, nap_s)
            loop_wall_s = monitor.last_voltage_wall_s - t0
            conflict = bus_conflict(mon_bus, monitor, injected)
            if conflict:
                raise RunFailed(conflict)
        except RuntimeError as err:  # RunFailed, NodeFailed, a server that did not start
            error, code = str(err), 1
        except Interrupted as err:
            error, code = f"interrupted by {err}", err.exit_code
        finally:
            t_stop = time.perf_counter()
            if nodes is not None:
                node_stats = nodes.stop()
            # a run that failed otherwise (a stall, a node's fault) after a second sender
            # joined: the conflict is the cause to name
            conflict = bus_conflict(mon_bus, monitor, injected) if mon_bus is not None else None
            if conflict and (error is None or not error.startswith("bus conflict:")):
                error = conflict if error is None else f"{conflict}; then: {error}"
                code = code or 1
            close_bus(mon_bus)
            phases["stop_s"] = time.perf_counter() - t_stop
            # then, on every path and in this order: the owned bus (server child or mesh
            # directory) by its callback, any remaining child by the supervisor, the
            # log by its context manager
    return RunResult(
        monitor=monitor,
        node_stats=node_stats,
        wall_s=time.perf_counter() - t_start,
        bus_description=spec.describe(),
        error=error,
        exit_code=code,
        loop_wall_s=loop_wall_s,
        phases_s=phases,
        placement=placement,
        recorder_nap_s=nap_s,
        bus_conflicts=list(monitor.bus_conflicts),
    )
