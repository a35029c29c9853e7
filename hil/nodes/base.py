"""A bus node: frame logic (testable in one process) behind one runner per mode.

A node's logic (:class:`FrameNode`) works on :class:`firmware_model.frames.CanFrame`
values only and knows no bus and no clock:

* lockstep: :meth:`FrameNode.start` gives the frames sent when the run starts,
  :meth:`FrameNode.on_frame` the frames sent in answer to one received frame;
* realtime: :meth:`FrameNode.tick` is one period of the node's own task, given the
  frames received since the previous tick.

:class:`NodeRunner` binds a node to a python-can bus and owns the invariants:
constructor filters from ``node.rx_ids``; standard 11-bit frames; per-identifier
sent/received counts; the stop flag is checked at least every ``poll_s``; every
loop is bounded in wall time (``max_wall_s``); a bus whose transport is gone raises
:class:`BusLost`; realtime cycles are paced by :class:`hil.timing.clock.RealtimeClock`
(the waiting time is spent draining the bus). ``spin_s`` is how long the runner
busy-polls the bus before it blocks: in realtime before each release, in lockstep for
the next frame (a node with a CPU of its own, hil.timing.placement ``split``).
"""

from __future__ import annotations

import threading
import time
from collections import Counter
from collections.abc import Callable
from typing import Protocol, TypeVar

import can

from firmware_model.com import RxResult
from firmware_model.frames import CanFrame
from hil.bus.selection import bus_gone_errors
from hil.timing.clock import RealtimeClock, RunQueueWait, without_gc_pauses
from hil.timing.diagnosis import CycleDiagnosis

MODES = ("lockstep", "realtime")
_Received = TypeVar("_Received")


class BusLost(RuntimeError):
    """The bus transport went away (e.g. the python-can-remote server died)."""


class FrameNode(Protocol):
    """The logic of one node; see the module docstring."""

    name: str
    rx_ids: tuple[int, ...]
    period_s: float

    @property
    def finished(self) -> bool: ...

    def start(self) -> list[CanFrame]: ...

    def on_frame(self, frame: CanFrame) -> list[CanFrame]: ...

    def tick(self, rx: list[CanFrame]) -> list[CanFrame]: ...

    def stats(self) -> dict: ...


def poll_then_block(recv: Callable[[float], _Received | None], spin_s: float, timeout_s: float,
                    now: Callable[[], float] = time.perf_counter) -> _Received | None:
    """``recv(0)`` again and again for up to ``spin_s`` (busy-polling: no wake-up is
    needed when the frame comes), then, if nothing came, ``recv(timeout_s)`` once."""
    if spin_s > 0:
        until = now() + spin_s
        while True:
            got = recv(0.0)
            if got is not None or now() >= until:
                return got if got is not None else recv(timeout_s)
    return recv(timeout_s)


def to_message(frame: CanFrame) -> can.Message:
    return can.Message(
        arbitration_id=frame.arbitration_id,
        data=frame.data,
        is_extended_id=False,
        dlc=len(frame.data),
    )


def to_frame(msg: can.Message) -> CanFrame:
    return CanFrame(msg.arbitration_id, bytes(msg.data))


def count_rx_checks(counter: Counter[str], rx: RxResult) -> None:
    """Add one cycle's receive checks of a COM channel to ``counter`` (frames/cycles)."""
    counter["e2e_errors"] += int(rx.e2e_error)
    counter["range_errors"] += int(rx.range_error)
    counter["length_errors"] += rx.length_errors
    counter["timed_out_cycles"] += int(rx.timed_out)
    counter["valid_frames"] += int(rx.valid)
    counter["rate_errors"] += int(rx.rate_error)


class NodeRunner:
    """Runs a :class:`FrameNode` on a python-can bus in lockstep or realtime mode."""

    def __init__(
        self,
        node: FrameNode,
        bus: can.BusABC,
        *,
        stop: threading.Event | None = None,
        max_wall_s: float = 3600.0,
        poll_s: float = 0.02,
        spin_s: float = 0.0,
        exit_when_finished: bool = False,
        now: Callable[[], float] = time.perf_counter,
        cpu_now: Callable[[], float] = time.thread_time,
        run_queue_wait: Callable[[], float | None] | None = None,
    ) -> None:
        self.node = node
        self.bus = bus
        self.stop = stop if stop is not None else threading.Event()
        self.max_wall_s = max_wall_s
        self.poll_s = poll_s
        self.spin_s = spin_s
        self.exit_when_finished = exit_when_finished
        self.now = now
        self.cpu_now = cpu_now  # this thread's CPU time (s): the overrun diagnosis
        # this thread's run-queue wait (s); None: a RunQueueWait opened by run_realtime
        self.run_queue_wait = run_queue_wait
        self.sent: Counter[int] = Counter()
        self.received: Counter[int] = Counter()
        self.clock: RealtimeClock | None = None
        self.t0_s: float | None = None  # start of the run on the ``now`` clock
        self._pending: list[CanFrame] = []
        # realtime: the overrun diagnosis (a fresh one per run_realtime)
        self.diagnosis = CycleDiagnosis(spin_s, now, cpu_now, run_queue_wait)

    # -- bus I/O (the only place that touches the bus) -----------------------------
    def _send(self, frames: list[CanFrame]) -> None:
        for frame in frames:
            try:
                self.bus.send(to_message(frame))
            except bus_gone_errors() as err:
                raise BusLost(f"{self.node.name}: send failed: {err!r}") from err
            self.sent[frame.arbitration_id] += 1

    def _recv(self, timeout_s: float) -> CanFrame | None:
        try:
            msg = self.bus.recv(timeout=max(0.0, timeout_s))
        except bus_gone_errors() as err:
            raise BusLost(f"{self.node.name}: receive failed: {err!r}") from err
        if msg is None or msg.is_error_frame or msg.is_remote_frame or msg.is_extended_id:
            return None
        if self.node.rx_ids and msg.arbitration_id not in self.node.rx_ids:
            return None
        self.received[msg.arbitration_id] += 1
        return to_frame(msg)

    # -- modes ---------------------------------------------------------------------
    def run(self, mode: str, t0_s: float | None = None) -> None:
        """Run ``mode``; realtime cycle k is released at ``t0_s + phase_s + k T``
        (``t0_s`` on the ``now`` clock, shared by all nodes of a run; default now)."""
        self.t0_s = self.now() if t0_s is None else t0_s
        if mode == "lockstep":
            self.run_lockstep()
        elif mode == "realtime":
            self.run_realtime(t0_s)
        else:
            raise ValueError(f"unknown mode {mode!r}")

    def run_lockstep(self) -> None:
        """Send the start frames, then answer frames until stopped (or finished)."""
        deadline = self.now() + self.max_wall_s
        self._send(self.node.start())
        while not self.stop.is_set() and self.now() < deadline:
            if self.exit_when_finished and self.node.finished:
                return
            frame = poll_then_block(self._recv, self.spin_s, self.poll_s, self.now)
            if frame is not None:
                self._send(self.node.on_frame(frame))

    def _drain_until(self, deadline_s: float) -> None:
        """Collect received frames until ``deadline_s``; busy-poll the last spin_s
        (telling the overrun diagnosis when it sleeps and when it busy-polls)."""
        diagnosis = self.diagnosis
        diagnosis.waiting()
        while True:
            remaining = deadline_s - self.now()
            if remaining <= 0:
                return
            if remaining > self.spin_s:
                diagnosis.sleeping()
                frame = self._recv(min(remaining - self.spin_s, self.poll_s))
            else:
                diagnosis.spinning()
                frame = self._recv(0.0)
            if frame is not None:
                self._pending.append(frame)
            if self.stop.is_set():
                return

    def _tick(self, _cycle: int) -> None:
        self.diagnosis.work_started()
        rx, self._pending = self._pending, []
        self._send(self.node.tick(rx))
        self.diagnosis.work_ended()

    @property
    def overrun_causes(self) -> list[dict]:
        """The first OVERRUN_LOG realtime overruns, diagnosed (hil.timing.diagnosis)."""
        return self.diagnosis.causes

    def run_realtime(self, t0_s: float | None = None) -> None:
        """Run ``node.tick`` every ``node.period_s`` of wall time until stopped.

        The release of tick k is ``t0_s + node.phase_s + k * period_s``: the corner
        samples at phase 0, the ECU runs half a period later (its inputs have
        arrived), so the corner has the ECU's answer before its next tick.
        """
        clock = RealtimeClock(
            self.node.period_s,
            now=self.now,
            wait=self._drain_until,
            skip_missed=getattr(self.node, "skip_missed", False),
        )
        self.clock = clock
        phase = getattr(self.node, "phase_s", 0.0)
        clock.start((self.now() if t0_s is None else t0_s) + phase)
        deadline = clock.t0_s + self.max_wall_s  # type: ignore[operator]
        own_wait = self.run_queue_wait is None  # opened here: it measures this thread
        if own_wait:
            self.run_queue_wait = RunQueueWait()
        diagnosis = self.diagnosis = CycleDiagnosis(self.spin_s, self.now, self.cpu_now,
                                                    self.run_queue_wait)
        try:
            with without_gc_pauses():  # the task loop creates no reference cycles
                diagnosis.begin()  # the set-up above is not the first cycle's
                while not self.stop.is_set() and self.now() < deadline:
                    if self.node.finished:
                        break
                    clock.run_cycle(self._tick)
                    diagnosis.after_cycle(clock)
        finally:
            if own_wait:
                self.run_queue_wait.close()  # type: ignore[union-attr]
                self.run_queue_wait = None
        # done: keep receiving (and counting) until stopped, no more task cycles
        while not self.exit_when_finished and not self.stop.is_set() and self.now() < deadline:
            self._drain_until(self.now() + self.poll_s)
        self._pending.clear()

    def stats(self) -> dict:
        """Frame counts per identifier (hex keys), node stats, realtime timing."""
        out = {
            "node": self.node.name,
            "sent": {f"0x{k:03X}": v for k, v in sorted(self.sent.items())},
            "received": {f"0x{k:03X}": v for k, v in sorted(self.received.items())},
            **self.node.stats(),
        }
        if callable(getattr(self.bus, "fault_stats", None)):
            # the node's bus is a fault-injecting wrapper (--fault): what it did
            from hil.faults.summary import fault_report

            out["faults"] = fault_report(self.bus, self.t0_s)
        if self.clock is not None:
            out["timing"] = {
                **self.clock.stats.summary(),
                "missed_releases": self.clock.missed_releases,
                **self.diagnosis.summary(),
            }
        return out
