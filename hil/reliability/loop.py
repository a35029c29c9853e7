"""Measured reactions to bus faults: the real ECU and corner, cycle by cycle, in one process.

:class:`FaultLoop` runs the closed loop of docs/architecture.md (cycle semantics) with
the real classes (:class:`plant.corner.BrakeCorner`, :class:`firmware_model.corner_com.CornerCom`,
:class:`firmware_model.ecu.EcuTask` with the ECU's default controller, the VCU's
:class:`hil.nodes.vcu.RequestPacker`), and every frame crosses real python-can
``virtual`` buses, each node's bus wrapped in a :class:`hil.faults.injector.FaultInjectingBus`
whose clock is the *simulated* time k T. So the fault sequence and the result depend
on the seed and the SPEC only (bit-identical reruns), and delays are in simulated ms.

Per cycle k:
1. corner sends CORNER_ClampForce for t = k T (MotorState when k % 10 == 0);
2. VCU sends VCU_BrakeRequest when k % 10 == 0 (the scenario's command at k T);
3. ECU drains its bus, runs cycle k (frames in identifier order, as the ECU node does),
   sends ECU_VoltageCmd (and ECU_Status when k % 10 == 0);
4. corner drains its bus, its COM checks the voltage frames, the plant integrates the
   driver's voltage over [k T, (k+1) T).

:func:`measure_reaction` turns a run into cycles from the injection to detection
(the receiving COM has no valid frame of that type in a cycle), to the safe reaction
(ECU: FAULT and 0 V with DriveEnable 0; corner: driver watchdog and 0 V) and to the
ECU_Status frame reporting it, plus the frames the fault affected.
"""

from __future__ import annotations

import copy
import itertools
from collections.abc import Callable
from dataclasses import dataclass, field

import can
import numpy as np

from firmware_model.com_contract import (
    CORNER_CLAMP_FORCE,
    CORNER_MOTOR_STATE,
    ECU_STATUS,
    ECU_VOLTAGE_CMD,
    VCU_BRAKE_REQUEST,
    DriverStatus,
    EcuState,
    load_contract,
)
from firmware_model.ecu import EcuTask, RawController
from firmware_model.frames import CanFrame
from firmware_model.controllers import make_ecu_controller
from firmware_model.scaling import CLAMP_FORCE, VOLTAGE
from hil.faults.spec import FaultPlan, parse_fault_spec
from hil.faults.injector import FaultInjectingBus
from hil.faults.spec import ROLE_SALT
from hil.nodes.factory import PERIOD_S
from hil.nodes.vcu import REQUEST_EVERY, RequestPacker
from plant.corner import BrakeCorner
from firmware_model.corner_com import CornerCom
from plant.params import PlantParams, load_params

BELIEF_TOLERANCE_N = 500  # a held value differs by a few N; a wrong one by kN
_channels = itertools.count()



class SimClock:
    """Simulated time in s: the loop sets it to k T before each cycle's bus traffic."""

    def __init__(self) -> None:
        self.now_s = 0.0

    def __call__(self) -> float:
        return self.now_s


@dataclass
class LoopTrace:
    """Per-cycle record of a run (arrays of ``cycles`` entries)."""

    ecu_state: np.ndarray
    ecu_voltage_raw: np.ndarray
    ecu_drive_enable: np.ndarray
    corner_driver_status: np.ndarray
    corner_voltage_raw: np.ndarray
    clamp_force_n: np.ndarray
    ecu_force_raw: np.ndarray  # the clamp force the ECU believes (last valid frame), 1 N
    sent_force_raw: np.ndarray  # what the corner put in CORNER_ClampForce, 1 N
    request_raw: np.ndarray
    ecu_rx_valid: dict[str, np.ndarray]
    ecu_rx_e2e_error: dict[str, np.ndarray]
    corner_rx_valid: np.ndarray
    corner_rx_e2e_error: np.ndarray
    status_frames: list[tuple[int, dict[str, int]]]  # (cycle, decoded raw ECU_Status)
    # the newest CORNER_ClampForce value the ECU's COM accepted in the cycle, 1 N (-1: none)
    ecu_rx_force_raw: np.ndarray
    # the newest ECU_VoltageCmd the corner's COM accepted in the cycle (-1 / 0: none):
    corner_cmd_enable: np.ndarray  # its DriveEnable
    corner_cmd_voltage_raw: np.ndarray  # its MotorVoltage, 0.01 V
    ecu_request_raw: np.ndarray  # the last valid VCU_BrakeRequest the ECU holds, 1 N
    ecu_force_estimated: np.ndarray  # the ECU brakes on its force estimate (DEGRADED), bool
    fault_stats: list[dict[str, object]] = field(default_factory=list)
    ecu_frames_rx: int = 0


class FaultLoop:
    """One closed-loop run with a fault plan applied to the senders' buses."""

    def __init__(
        self,
        plan: FaultPlan | str | None = None,
        *,
        request_n: Callable[[float], float] = lambda t: 10_000.0 if t >= 0.01 else 0.0,
        params: PlantParams | None = None,
        controller: RawController | None = None,
    ) -> None:
        if isinstance(plan, str):
            plan = parse_fault_spec(plan)
        self.plan = plan
        self.request_n = request_n
        self.contract = load_contract()
        # loaded once: a fault run and its fault-free reference must use the same files
        self.params = params if params is not None else load_params()
        self.controller = controller if controller is not None else make_ecu_controller()

    def with_plan(self, plan: FaultPlan | str | None) -> FaultLoop:
        """The same loop (plant parameters, controller, request) with another plan."""
        return FaultLoop(plan, request_n=self.request_n, params=self.params, controller=self.controller)

    def _bus(self, channel: str, node: str, clock: SimClock) -> can.BusABC:
        inner = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
        if self.plan is None:
            return inner
        return FaultInjectingBus(inner, self.plan, salt=ROLE_SALT[node], clock=clock)

    @staticmethod
    def _drain(bus: can.BusABC) -> list[CanFrame]:
        out = []
        while (msg := bus.recv(0)) is not None:
            if msg.is_error_frame or msg.is_remote_frame or msg.dlc > 8:
                continue
            out.append(CanFrame(msg.arbitration_id, bytes(msg.data)))
        return out

    @staticmethod
    def _send(bus: can.BusABC, frames: list[CanFrame]) -> None:
        for f in frames:
            bus.send(can.Message(arbitration_id=f.arbitration_id, data=f.data, is_extended_id=False))

    def run(self, cycles: int) -> LoopTrace:
        clock = SimClock()
        channel = f"fault-loop-{next(_channels)}"
        buses = {node: self._bus(channel, node, clock) for node in ("plant", "ecu", "vcu")}
        corner = BrakeCorner(self.params)
        corner.reset()
        corner_com = CornerCom(contract=self.contract)
        ecu = EcuTask(copy.deepcopy(self.controller), contract=self.contract)
        packer = RequestPacker()
        status_layout = self.contract.frame(ECU_STATUS)
        status_id = status_layout.frame_id
        force_layout = self.contract.frame(CORNER_CLAMP_FORCE)
        watched = (CORNER_CLAMP_FORCE, CORNER_MOTOR_STATE, VCU_BRAKE_REQUEST)
        tr = LoopTrace(
            ecu_state=np.zeros(cycles, np.int64),
            ecu_voltage_raw=np.zeros(cycles, np.int64),
            ecu_drive_enable=np.zeros(cycles, np.int64),
            corner_driver_status=np.zeros(cycles, np.int64),
            corner_voltage_raw=np.zeros(cycles, np.int64),
            clamp_force_n=np.zeros(cycles),
            ecu_force_raw=np.zeros(cycles, np.int64),
            sent_force_raw=np.zeros(cycles, np.int64),
            request_raw=np.zeros(cycles, np.int64),
            ecu_rx_valid={n: np.zeros(cycles, bool) for n in watched},
            ecu_rx_e2e_error={n: np.zeros(cycles, bool) for n in watched},
            corner_rx_valid=np.zeros(cycles, bool),
            corner_rx_e2e_error=np.zeros(cycles, bool),
            status_frames=[],
            ecu_rx_force_raw=np.full(cycles, -1, np.int64),
            corner_cmd_enable=np.full(cycles, -1, np.int64),
            corner_cmd_voltage_raw=np.zeros(cycles, np.int64),
            ecu_request_raw=np.zeros(cycles, np.int64),
            ecu_force_estimated=np.zeros(cycles, bool),
        )
        request_raw = 0
        try:
            for k in range(cycles):
                clock.now_s = k * PERIOD_S
                sensors = corner.sensors()
                tr.clamp_force_n[k] = sensors.clamp_force_n
                sensor_frames = corner_com.transmit(sensors)
                tr.sent_force_raw[k] = force_layout.unpack(sensor_frames[0].data)["ClampForce_Measured"]
                self._send(buses["plant"], sensor_frames)
                if k % REQUEST_EVERY == 0:
                    request_raw = CLAMP_FORCE.physical_to_raw(self.request_n(k * PERIOD_S))
                    self._send(buses["vcu"], [packer.pack(request_raw)])
                tr.request_raw[k] = request_raw
                rx = self._drain(buses["ecu"])
                tr.ecu_frames_rx += len(rx)
                out = ecu.step(sorted(rx, key=lambda f: f.arbitration_id))
                self._send(buses["ecu"], out)
                for name in watched:
                    tr.ecu_rx_valid[name][k] = ecu.rx[name].valid
                    tr.ecu_rx_e2e_error[name][k] = ecu.rx[name].invalid_frame
                force_rx = ecu.rx[CORNER_CLAMP_FORCE].values
                if force_rx is not None:
                    tr.ecu_rx_force_raw[k] = force_rx["ClampForce_Measured"]
                tr.ecu_request_raw[k] = ecu.request_last_valid_raw
                tr.ecu_force_estimated[k] = ecu.force_estimated
                tr.ecu_state[k] = int(ecu.state)
                tr.ecu_force_raw[k] = ecu.force_raw
                tr.ecu_voltage_raw[k] = ecu.voltage_raw
                tr.ecu_drive_enable[k] = ecu.drive_enable
                corner_rx = self._drain(buses["plant"])
                voltage_raw = corner_com.receive(corner_rx)
                assert corner_com.last_rx is not None
                tr.corner_rx_valid[k] = corner_com.last_rx.valid
                tr.corner_rx_e2e_error[k] = corner_com.last_rx.invalid_frame
                if corner_com.last_rx.values is not None:
                    tr.corner_cmd_enable[k] = corner_com.last_rx.values["VoltageCmd_DriveEnable"]
                    tr.corner_cmd_voltage_raw[k] = corner_com.last_rx.values["VoltageCmd_MotorVoltage"]
                tr.corner_driver_status[k] = int(corner_com.driver_status)
                tr.corner_voltage_raw[k] = voltage_raw
                for f in self._drain(buses["vcu"]):
                    if f.arbitration_id == status_id and len(f.data) == status_layout.dlc:
                        tr.status_frames.append((k, status_layout.unpack(f.data)))
                corner.advance(VOLTAGE.to_physical(voltage_raw), PERIOD_S)
        finally:
            for bus in buses.values():
                if isinstance(bus, FaultInjectingBus):
                    tr.fault_stats.extend(bus.fault_stats())
                bus.shutdown()
        return tr


# ---------------------------------------------------------------------- measurement


@dataclass(frozen=True)
class Reaction:
    """Cycles from the injection cycle to each milestone (None: never happened)."""

    spec: str
    frame: str
    inject_cycle: int
    detect_cycles: int | None  # receiver had no valid frame of that type in a cycle
    reaction_cycles: int | None  # safe state: ECU FAULT + 0 V / corner watchdog + 0 V
    reported_cycles: int | None  # ECU_Status on the bus shows FAULT (or WATCHDOG flag)
    degraded_cycles: int | None  # ECU DEGRADED (request faults)
    recovered_cycles: int | None  # back to ACTIVE (ECU) / driver ACTIVE (corner) after
    frames_affected: int
    e2e_errors: int  # cycles in which the receiver flagged an invalid frame
    max_force_dev_n: float  # largest |F - F_nominal| over the run after injection, N
    final_state: str
    belief_error_cycles: int = 0  # cycles the controlling ECU used a force > 500 N off what was sent
    max_belief_error_n: float = 0.0  # largest |believed - sent| clamp force after injection, N
    # (both count only ACTIVE / DEGRADED cycles: in FAULT the ECU drives 0 V)
    unwanted_drive_cycles: int = 0  # corner applied a voltage while the ECU's command said DriveEnable 0
    lost_drive_cycles: int = 0  # ECU ACTIVE/DEGRADED commanding a voltage, corner applying 0 V

    def row(self) -> dict[str, object]:
        return self.__dict__.copy()


def _first(mask: np.ndarray, start: int) -> int | None:
    idx = np.flatnonzero(mask[start:])
    return int(idx[0]) if idx.size else None


def _first_after(mask: np.ndarray, k0: int, offset: int | None) -> int | None:
    """Cycles from ``k0`` to the first True at or after ``k0 + offset`` (None if none
    or if ``offset`` is None)."""
    if offset is None:
        return None
    idx = _first(mask, k0 + offset)
    return None if idx is None else idx + offset


def measure_reaction(
    spec: str,
    frame: str,
    inject_cycle: int,
    trace: LoopTrace,
    nominal: LoopTrace | None = None,
) -> Reaction:
    """Milestones of ``trace`` after ``inject_cycle`` for a fault on ``frame``."""
    k0 = inject_cycle
    fault = EcuState.FAULT.value
    if frame == ECU_VOLTAGE_CMD:
        detect = _first(~trace.corner_rx_valid, k0)
        safe = (trace.corner_driver_status == int(DriverStatus.WATCHDOG)) & (trace.corner_voltage_raw == 0)
        reaction = _first(safe, k0)
        reported = next(
            (k - k0 for k, s in trace.status_frames if k >= k0 and s["Status_FltDriverWatchdog"] == 1), None
        )
        recovered = _first_after(trace.corner_driver_status == int(DriverStatus.ACTIVE), k0, reaction)
        e2e = int(trace.corner_rx_e2e_error[k0:].sum())
    else:
        detect = _first(~trace.ecu_rx_valid[frame], k0) if frame in trace.ecu_rx_valid else None
        safe = (trace.ecu_state == fault) & (trace.ecu_voltage_raw == 0) & (trace.ecu_drive_enable == 0)
        reaction = _first(safe, k0)
        reported = next((k - k0 for k, s in trace.status_frames if k >= k0 and s["Status_EcuState"] == fault), None)
        recovered = _first_after(trace.ecu_state == EcuState.ACTIVE.value, k0, reaction)
        e2e = int(trace.ecu_rx_e2e_error[frame][k0:].sum()) if frame in trace.ecu_rx_e2e_error else 0
    degraded = _first(trace.ecu_state == EcuState.DEGRADED.value, k0)
    if frame == VCU_BRAKE_REQUEST and degraded is not None:
        recovered = _first_after(trace.ecu_state == EcuState.ACTIVE.value, k0, degraded)
    affected = sum(int(s["affected"]) for s in trace.fault_stats)  # type: ignore[call-overload]
    dev = 0.0
    if nominal is not None:
        dev = float(np.max(np.abs(trace.clamp_force_n[k0:] - nominal.clamp_force_n[k0:])))
    # only cycles in which the ECU controls (ACTIVE, DEGRADED): in FAULT it drives 0 V
    # and the force it holds is used for nothing
    in_control = np.isin(trace.ecu_state[k0:], (EcuState.ACTIVE.value, EcuState.DEGRADED.value))
    belief = np.abs(trace.ecu_force_raw[k0:] - trace.sent_force_raw[k0:]) * in_control
    applied = trace.corner_voltage_raw[k0:] != 0
    unwanted = applied & (trace.ecu_drive_enable[k0:] == 0)
    lost = in_control & (trace.ecu_drive_enable[k0:] == 1) & (trace.ecu_voltage_raw[k0:] != 0) & ~applied
    return Reaction(
        spec, frame, k0, detect, reaction, reported, degraded, recovered, affected, e2e, dev,
        EcuState(int(trace.ecu_state[-1])).name,
        int((belief > BELIEF_TOLERANCE_N).sum()), float(belief.max()) if belief.size else 0.0,
        int(unwanted.sum()), int(lost.sum()),
    )
