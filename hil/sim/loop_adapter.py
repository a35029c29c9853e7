"""The full bus contract inside the one-process closed loop (no bus).

:class:`FullEcuCycle` is a :class:`hil.sim.closed_loop.CycleController` that runs, per
cycle, exactly what the three nodes of `emb-hil run` do, in the same order, with
the same classes: the corner COM packs the sensor frames of cycle k
(:class:`firmware_model.corner_com.CornerCom`), the VCU packs its request when k % 10 == 0
(:class:`hil.nodes.vcu.RequestPacker`), :class:`firmware_model.ecu.EcuTask` runs
cycle k on them (identifier order, as :class:`hil.nodes.ecu.EcuNode`), and the
corner COM checks the ECU_VoltageCmd and returns the voltage its driver applies.
The closed loop's plant then holds that voltage over [k T, (k+1) T).

It records the ECU_VoltageCmd payloads, so the closed loop's frame sequence can be
compared byte for byte with the one recorded on a bus in lockstep.
"""

from __future__ import annotations

from firmware_model.ecu import EcuTask
from firmware_model.frames import CanFrame
from firmware_model.controllers import make_ecu_controller
from hil.nodes.monitor import ID_VOLTAGE
from hil.nodes.vcu import RequestPacker
from firmware_model.corner_com import CornerCom


class FullEcuCycle:
    """CycleController: corner COM -> (VCU) -> EcuTask -> corner COM, per cycle."""

    def __init__(self, task: EcuTask | None = None, tables_path=None) -> None:  # noqa: ANN001
        self.task = task if task is not None else EcuTask(make_ecu_controller(tables_path=tables_path))
        self.corner_com = CornerCom()
        self.packer = RequestPacker()
        self.voltage_frames: list[bytes] = []

    def sensor_frames(self, k: int, frames: list[CanFrame]) -> list[CanFrame]:
        """The corner's frames of cycle ``k`` as the ECU gets them (all: override to
        lose some, :mod:`hil.sim.sensor_loss`)."""
        return frames

    def cycle(self, inputs) -> int:  # noqa: ANN001 - hil.sim.closed_loop.CycleInputs
        frames: list[CanFrame] = self.sensor_frames(inputs.k, list(self.corner_com.transmit(inputs.sensors)))
        if inputs.request_updated:
            frames.append(self.packer.pack(inputs.request_raw))
        out = self.task.step(sorted(frames, key=lambda f: f.arbitration_id))
        commands = [f for f in out if f.arbitration_id == ID_VOLTAGE]
        self.voltage_frames.extend(f.data for f in commands)
        return self.corner_com.receive(commands)
