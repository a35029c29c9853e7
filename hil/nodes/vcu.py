"""The VCU node: plays a scenario as VCU_BrakeRequest frames every 10 ms.

Cycle semantics (docs/architecture.md): for ECU cycle k with k % 10 == 0 the request
is the scenario's command at t = k T, rounded to the signal's LSB (1 N, half away
from zero, saturated; :data:`firmware_model.scaling.CLAMP_FORCE`).

* lockstep: request 0 is sent at the start; request k (k % 10 == 0, 0 < k < cycles)
  is sent when CORNER_MotorState of cycle k arrives (the corner sends it every 10th
  cycle, with ClampForce, once it has integrated cycle k - 1), so the VCU is woken once
  per 10 cycles, not by every 1 ms frame. The ECU waits for all three frames of such a
  cycle, so the order in which they arrive changes no result;
* realtime: one tick per 10 ms of wall time, request at t = tick * 10 ms.

It receives ECU_Status (the DBC names the VCU as its receiver) and counts it.
CORNER_MotorState it receives only as the clock of the lockstep run (the DBC's
receiver is the ECU; the VCU does not decode it). It does not receive ECU_VoltageCmd
(1 kHz, for the corner only): an ECU frame that wakes one process less per cycle.

The frame is packed with the DBC layout and protected with E2E profile 2 (Data ID
list from the DBC), exactly as the ECU's COM layer checks it.
"""

from __future__ import annotations

from pathlib import Path

from firmware_model.com_contract import VCU_BRAKE_REQUEST, load_contract, period_cycles
from firmware_model.e2e import E2EP02Config, P02Protector
from firmware_model.frames import CanFrame
from firmware_model.scaling import CLAMP_FORCE
from hil.nodes.monitor import ID_MOTOR, ID_REQUEST, ID_STATUS
from hil.scenarios import Scenario

REQUEST_EVERY = period_cycles(VCU_BRAKE_REQUEST)  # ECU cycles per VCU_BrakeRequest (the DBC's)


class RequestPacker:
    """VCU_BrakeRequest payloads with counter and CRC (E2E profile 2)."""

    def __init__(self, dbc_path: Path | None = None) -> None:
        self.layout = load_contract(dbc_path).frame(VCU_BRAKE_REQUEST)
        assert self.layout.frame_id == ID_REQUEST
        self.protector = P02Protector(E2EP02Config(self.layout.data_id_list, self.layout.dlc))

    def pack(self, request_raw: int) -> CanFrame:
        data = self.layout.pack({"BrakeRequest_ClampForce": request_raw})
        self.protector.protect(data)
        return CanFrame(ID_REQUEST, bytes(data))


class VcuNode:
    """See the module docstring. ``cycles`` ECU cycles make the scenario."""

    name = "vcu"
    rx_ids = (ID_MOTOR, ID_STATUS)
    clock_ids = (ID_MOTOR,)  # received only as the lockstep clock (no fault touches it)

    def __init__(self, scenario: Scenario, cycles: int, period_s: float = 1e-3) -> None:
        self.scenario = scenario
        self.cycles = cycles
        self.ecu_period_s = period_s
        self.period_s = period_s * REQUEST_EVERY
        self.packer = RequestPacker()
        self.motor_frames = 0  # CORNER_MotorState received (lockstep: the 10th cycles)
        self.status_frames = 0  # ECU_Status received (the VCU is its receiver)
        self.requests: list[int] = []
        self._ticks = 0

    @property
    def finished(self) -> bool:
        """Every request of the scenario sent (cycles 0, 10, ... below ``cycles``)."""
        return len(self.requests) * REQUEST_EVERY >= self.cycles

    def request_raw(self, cycle: int) -> int:
        """The request of ECU cycle ``cycle`` in raw N."""
        return CLAMP_FORCE.physical_to_raw(self.scenario.request_n(cycle * self.ecu_period_s))

    def _request(self, cycle: int) -> list[CanFrame]:
        raw = self.request_raw(cycle)
        self.requests.append(raw)
        return [self.packer.pack(raw)]

    # lockstep
    def start(self) -> list[CanFrame]:
        return self._request(0) if self.cycles > 0 else []

    def on_frame(self, frame: CanFrame) -> list[CanFrame]:
        if frame.arbitration_id == ID_STATUS:
            self.status_frames += 1
            return []
        if frame.arbitration_id != ID_MOTOR:
            return []
        self.motor_frames += 1
        k = (self.motor_frames - 1) * REQUEST_EVERY  # MotorState comes in cycles 0, 10, ...
        if 0 < k < self.cycles:  # request 0 went at the start
            return self._request(k)
        return []

    # realtime
    def tick(self, rx: list[CanFrame]) -> list[CanFrame]:
        self.motor_frames += sum(1 for f in rx if f.arbitration_id == ID_MOTOR)
        self.status_frames += sum(1 for f in rx if f.arbitration_id == ID_STATUS)
        cycle = self._ticks * REQUEST_EVERY
        if cycle >= self.cycles:
            return []
        self._ticks += 1
        return self._request(cycle)

    def stats(self) -> dict:
        return {"requests_sent": len(self.requests), "status_frames": self.status_frames}
