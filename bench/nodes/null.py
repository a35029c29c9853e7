"""Null nodes: the lockstep loop's frames with none of its work (a benchmark's floor).

``null-plant``, ``null-ecu`` and ``null-vcu`` send the frames the corner, the ECU and
the VCU send, with the same identifiers, lengths and lockstep pacing (architecture.md,
cycle semantics), in answer to the same frames: ClampForce every cycle and MotorState
every 10th in answer to ECU_VoltageCmd; ECU_VoltageCmd (and ECU_Status every 10th) once
a cycle's inputs are complete; VCU_BrakeRequest in answer to MotorState. They run in the
same runner (:class:`hil.nodes.base.NodeRunner`) on the same bus, but compute nothing:
no plant, no COM, no E2E, no controller; every payload is zeros. A lockstep loop of
these nodes costs what the harness and the bus cost, so `emb-hil bench hil` reports it
as the floor under the loop of the real nodes: what the cycle would be if their work
took no time at all (compiled node logic, say).
"""

from __future__ import annotations

from firmware_model.frames import CanFrame
from hil.nodes.monitor import ID_FORCE, ID_MOTOR, ID_REQUEST, ID_STATUS, ID_VOLTAGE
from hil.nodes.vcu import REQUEST_EVERY  # cycles per MotorState, BrakeRequest, ECU_Status
_FORCE, _MOTOR = CanFrame(ID_FORCE, bytes(4)), CanFrame(ID_MOTOR, bytes(8))
_VOLTAGE, _STATUS = CanFrame(ID_VOLTAGE, bytes(4)), CanFrame(ID_STATUS, bytes(8))
_REQUEST = CanFrame(ID_REQUEST, bytes(4))


class _NullNode:
    """What every null node shares: ``cycles`` cycles, lockstep only (no realtime task)."""

    name = "null"
    modes = ("lockstep",)  # hil.nodes.main refuses any other --mode
    rx_ids: tuple[int, ...] = ()
    period_s = 1e-3

    def __init__(self, cycles: int) -> None:
        self.cycles = cycles
        self.k = 0  # the cycle the node is in

    @property
    def finished(self) -> bool:
        return self.k >= self.cycles

    def start(self) -> list[CanFrame]:
        return []

    def tick(self, rx: list[CanFrame]) -> list[CanFrame]:
        return []

    def stats(self) -> dict:
        return {"cycles": self.k}


class NullCorner(_NullNode):
    """Sends the sensor frames of cycle 0 at the start, those of k + 1 per voltage frame."""

    name = "null-plant"
    rx_ids = (ID_VOLTAGE,)

    def _sensors(self) -> list[CanFrame]:
        return [_FORCE, _MOTOR] if self.k % REQUEST_EVERY == 0 else [_FORCE]

    def start(self) -> list[CanFrame]:
        return self._sensors()

    def on_frame(self, frame: CanFrame) -> list[CanFrame]:
        if self.finished:
            return []
        self.k += 1
        return [] if self.finished else self._sensors()


class NullEcu(_NullNode):
    """Answers cycle k once its inputs have come (ClampForce; + MotorState and
    BrakeRequest when k % 10 == 0), as :class:`hil.nodes.ecu.EcuNode` does."""

    name = "null-ecu"
    rx_ids = (ID_FORCE, ID_MOTOR, ID_REQUEST)

    def __init__(self, cycles: int) -> None:
        super().__init__(cycles)
        self._have: set[int] = set()

    def on_frame(self, frame: CanFrame) -> list[CanFrame]:
        self._have.add(frame.arbitration_id)
        due = {ID_FORCE, ID_MOTOR, ID_REQUEST} if self.k % REQUEST_EVERY == 0 else {ID_FORCE}
        if not due <= self._have:
            return []
        self._have = set()
        out = [_VOLTAGE, _STATUS] if self.k % REQUEST_EVERY == 0 else [_VOLTAGE]
        self.k += 1
        return out


class NullVcu(_NullNode):
    """Sends request 0 at the start, request k on the MotorState of cycle k."""

    name = "null-vcu"
    rx_ids = (ID_MOTOR, ID_STATUS)
    clock_ids = (ID_MOTOR,)

    def __init__(self, cycles: int) -> None:
        super().__init__(cycles)
        self.motor_frames = 0
        self.requests_sent = 0

    def start(self) -> list[CanFrame]:
        self.requests_sent += 1
        return [_REQUEST]

    def on_frame(self, frame: CanFrame) -> list[CanFrame]:
        if frame.arbitration_id != ID_MOTOR:
            return []
        self.motor_frames += 1
        self.k = (self.motor_frames - 1) * REQUEST_EVERY  # MotorState comes in cycles 0, 10, ...
        if not 0 < self.k < self.cycles:
            return []
        self.requests_sent += 1
        return [_REQUEST]

    def stats(self) -> dict:
        return {"requests_sent": self.requests_sent}


# Entry points ``null-plant``, ``null-ecu``, ``null-vcu`` (group ``emb_hil.nodes``): the
# null nodes of a run of ``options.cycles`` cycles (hil.nodes.factory.NodeOptions).
def null_plant(options) -> NullCorner:  # noqa: ANN001 - NodeOptions
    return NullCorner(options.cycles)


def null_ecu(options) -> NullEcu:  # noqa: ANN001 - NodeOptions
    return NullEcu(options.cycles)


def null_vcu(options) -> NullVcu:  # noqa: ANN001 - NodeOptions
    return NullVcu(options.cycles)
