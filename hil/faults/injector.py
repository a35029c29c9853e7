"""Fault injection as a python-can bus: wrap any bus, break its frames on purpose.

:class:`FaultInjectingBus` is a :class:`can.BusABC` around another bus (virtual,
remote, socketcan, a real adapter): every frame the node sends (``dir=tx``) or receives
(``dir=rx``) goes through a :class:`hil.faults.engine.FaultEngine` that drops, delays,
corrupts, re-sequences, freezes or floods as a :class:`hil.faults.spec.FaultPlan` says
(the decisions, their seeding and their events are that module's).

Delays are the one wall-clock element: a delayed frame is released once the bus's
clock (injectable, default :func:`time.monotonic`) passes its due time, on the next
``send``/``recv`` call (``recv`` with a timeout waits for it).
"""

from __future__ import annotations

import heapq
import itertools
import time
from collections.abc import Callable, Iterable

import can

from hil.faults.engine import FaultEngine, FaultEvent, Reprotect, default_reprotect
from hil.faults.spec import FaultPlan, parse_fault_spec

#: importable from here as before the engine moved to hil.faults.engine
__all__ = ["FaultEngine", "FaultEvent", "FaultInjectingBus", "Reprotect", "default_reprotect",
           "wrap_bus"]


class FaultInjectingBus(can.BusABC):
    """A python-can bus that applies a fault plan to the frames of the bus it wraps.

    ``FaultInjectingBus(inner, plan_or_spec, seed=None, salt=0, reprotect=None,
    clock=time.monotonic, rx_exempt=())``; ``plan_or_spec`` is a :class:`FaultPlan` or a
    SPEC string (``seed`` overrides the plan's); received frames with an identifier in
    ``rx_exempt`` pass untouched, in arrival order behind any delayed frame already due,
    and count in no fault's frame index, window or random draws (a node that takes them
    only as the clock of a lockstep run is not one of their receivers). Shutting the
    wrapper down shuts the inner bus down; delayed frames still pending then are
    discarded and counted in ``pending_dropped``.
    """

    def __init__(
        self,
        inner: can.BusABC,
        plan: FaultPlan | str,
        *,
        seed: int | None = None,
        salt: int = 0,
        reprotect: Reprotect | None = None,
        clock: Callable[[], float] = time.monotonic,
        rx_exempt: Iterable[int] = (),
        **kwargs: object,
    ) -> None:
        self.rx_exempt = frozenset(rx_exempt)
        if isinstance(plan, str):
            plan = parse_fault_spec(plan)
        if seed is not None:
            plan = FaultPlan(plan.faults, seed, plan.text)
        self.inner = inner
        self.plan = plan
        self._clock = clock
        self.tx_engine = FaultEngine(plan, "tx", salt=salt, reprotect=reprotect)
        self.rx_engine = FaultEngine(plan, "rx", salt=salt, reprotect=reprotect)
        self._tx_pending: list[tuple[float, int, can.Message]] = []
        self._rx_pending: list[tuple[float, int, can.Message]] = []
        self._seq = itertools.count()
        self.pending_dropped = 0
        self.channel_info = f"faults[{plan.describe()}] over {getattr(inner, 'channel_info', inner)}"
        super().__init__(channel=getattr(inner, "channel", None) or "faults", **kwargs)  # type: ignore[arg-type]

    @property
    def events(self) -> list[FaultEvent]:
        return sorted(self.tx_engine.events + self.rx_engine.events, key=lambda e: (e.time_s, e.fault_index))

    def fault_stats(self) -> list[dict[str, object]]:
        return self.tx_engine.stats() + self.rx_engine.stats()

    # -- transmit ------------------------------------------------------------------------

    def _pump_tx(self, now_s: float, timeout: float | None = None) -> None:
        while self._tx_pending and self._tx_pending[0][0] <= now_s:
            _, _, msg = heapq.heappop(self._tx_pending)
            self.inner.send(msg, timeout)

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        now_s = self._clock()
        self._pump_tx(now_s, timeout)
        for due_s, out in self.tx_engine.process(msg, now_s):
            if due_s <= now_s:
                self.inner.send(out, timeout)
            else:
                heapq.heappush(self._tx_pending, (due_s, next(self._seq), out))

    def flush_pending(self) -> None:
        """Send every delayed frame now due (the bus clock decides)."""
        self._pump_tx(self._clock())

    # -- receive -------------------------------------------------------------------------

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        start_s = self._clock()
        deadline = None if timeout is None else start_s + timeout
        while True:
            now_s = self._clock()
            self._pump_tx(now_s)
            if self._rx_pending and self._rx_pending[0][0] <= now_s:
                return heapq.heappop(self._rx_pending)[2], False
            wait: float | None = None if deadline is None else max(0.0, deadline - now_s)
            for pending in (self._tx_pending, self._rx_pending):
                if pending:
                    until = max(0.0, pending[0][0] - now_s)
                    wait = until if wait is None else min(wait, until)
            msg = self.inner.recv(wait)
            if msg is not None and msg.arbitration_id in self.rx_exempt:
                heapq.heappush(self._rx_pending, (self._clock(), next(self._seq), msg))
                continue
            if msg is not None:
                for due_s, out in self.rx_engine.process(msg, self._clock()):
                    heapq.heappush(self._rx_pending, (due_s, next(self._seq), out))
                continue
            if deadline is not None and self._clock() >= deadline:
                if self._rx_pending and self._rx_pending[0][0] <= self._clock():
                    continue
                return None, False

    # -- life cycle ----------------------------------------------------------------------

    @property
    def state(self) -> can.BusState:
        return self.inner.state

    def shutdown(self) -> None:
        if getattr(self, "_is_shutdown", False):
            return
        self.pending_dropped = len(self._tx_pending) + len(self._rx_pending)
        self._tx_pending.clear()
        self._rx_pending.clear()
        try:
            super().shutdown()
        finally:
            self.inner.shutdown()


def wrap_bus(
    bus: can.BusABC, spec: FaultPlan | str | None, *, salt: int = 0, reprotect: Reprotect | None = None
) -> can.BusABC:
    """``bus`` itself when there is no fault plan, else a FaultInjectingBus around it."""
    if spec is None or (isinstance(spec, FaultPlan) and not spec.faults):
        return bus
    return FaultInjectingBus(bus, spec, salt=salt, reprotect=reprotect)
