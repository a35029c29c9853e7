"""The brake-corner node: :class:`plant.corner.BrakeCorner` behind
:class:`firmware_model.corner_com.CornerCom`.

* lockstep (architecture.md, cycle semantics): ``start`` sends the sensor frames of
  cycle 0 (t = 0); each ECU_VoltageCmd of cycle k is checked by the corner COM
  (E2E, range, driver watchdog), the resulting voltage is held over
  [k T, (k+1) T) and the frames of cycle k + 1 are sent. After ``cycles`` voltage
  frames the plant has reached the scenario's end and sends nothing more.
* realtime: one tick per period T of wall time: the voltage frames that arrived
  during the previous period go through the COM, the plant advances one period
  with that voltage held, then sends the new sensor frames (tick 0 only sends).
"""

from __future__ import annotations

import sys
from collections import Counter
from typing import TYPE_CHECKING

from firmware_model.com_contract import ECU_VOLTAGE_CMD
from firmware_model.corner_com import CornerCom
from firmware_model.frames import CanFrame
from hil.nodes.base import count_rx_checks
from hil.nodes.monitor import ID_VOLTAGE
from plant._numba_cache import COMPILE_NOTICE

if TYPE_CHECKING:  # the compiled plant is imported by create() (the summary reads rx_ids only)
    from plant.corner import BrakeCorner

#: the plant node's first stderr line when numba compiles the model (no cache yet);
#: `emb-hil run` shows it while it waits for the nodes (hil.run.hosts)
COMPILING_NOTICE = f"plant: {COMPILE_NOTICE}"


class CornerNode:
    """See the module docstring."""

    name = "plant"
    rx_ids = (ID_VOLTAGE,)

    def __init__(self, corner: BrakeCorner, com: CornerCom, cycles: int,
                 period_s: float = 1e-3) -> None:
        self.corner = corner
        self.com = com
        self.cycles = cycles
        self.period_s = period_s
        self.voltage_id = com.contract.frame(ECU_VOLTAGE_CMD).frame_id  # ID_VOLTAGE by default
        self.applied = 0  # voltage commands applied (= lockstep cycles completed)
        self.rx_checks: Counter[str] = Counter()  # the corner COM's checks of ECU_VoltageCmd
        self._ticks = 0

    @classmethod
    def create(cls, options) -> CornerNode:  # noqa: ANN001 - hil.nodes.factory.NodeOptions
        from plant.corner import BrakeCorner
        from plant.integrator import compiled_code_cached
        from plant.physics import load_checked_params as load_params

        if not compiled_code_cached():
            print(COMPILING_NOTICE, file=sys.stderr, flush=True)
        corner = BrakeCorner(load_params(options.params_path))
        # compile (numba) the model and the sensor read-out before the run starts (a
        # first call in realtime would cost several periods), then reset
        corner.advance(0.0, options.period_s)
        corner.sensors()
        corner.reset()
        return cls(corner, CornerCom(), options.cycles, options.period_s)

    @property
    def finished(self) -> bool:
        return self.applied >= self.cycles

    def _apply(self, frames: list[CanFrame]) -> None:
        self.com.receive(frames)
        if self.com.last_rx is not None:
            count_rx_checks(self.rx_checks, self.com.last_rx)
        self.corner.advance(self.com.voltage_v, self.period_s)
        self.applied += 1

    # lockstep
    def start(self) -> list[CanFrame]:
        return self.com.transmit(self.corner.sensors())

    def on_frame(self, frame: CanFrame) -> list[CanFrame]:
        if frame.arbitration_id != self.voltage_id or self.finished:
            return []
        self._apply([frame])
        if self.finished:
            return []
        return self.com.transmit(self.corner.sensors())

    # realtime
    def tick(self, rx: list[CanFrame]) -> list[CanFrame]:
        if self._ticks > self.cycles:
            return []
        if self._ticks > 0:
            self._apply([f for f in rx if f.arbitration_id == self.voltage_id])
        self._ticks += 1
        if self._ticks > self.cycles:
            return []  # the last period's voltage is applied; nothing more to send
        return self.com.transmit(self.corner.sensors())

    def stats(self) -> dict:
        s = self.corner.sensors()
        return {
            "cycles_applied": self.applied,
            "sim_time_s": self.corner.time_s,
            "driver_status": self.com.driver_status.name,
            "watchdog_trips": self.com.watchdog_trips,
            "final_clamp_force_n": s.clamp_force_n,
            "rx_checks": {"ECU_VoltageCmd": dict(self.rx_checks)},
        }
