"""A passive listener that checks and decodes everything on the bus.

:class:`BusMonitor` is what a rig's bus analyser does, from the frames alone (so it
works with a real ECU or a real corner on one side): per identifier it counts frames,
E2E CRC errors (profile 2, Data ID list from the DBC attribute ``E2E_DataIDList``)
and lost frames (gaps in the 4-bit alive counter); it decodes the signals the
summary needs with cantools (raw integers) and keeps, in bus order:

* the ECU_VoltageCmd payloads (the sequence compared for determinism/equivalence);
* per cycle k (k-th ECU_VoltageCmd): voltage raw, drive enable, the last clamp force
  and request seen before it;
* the ECU state history from ECU_Status (transitions, with the cycle);
* bus conflicts (:meth:`BusMonitor.check_senders`): a contract identifier sent by two
  nodes. A bus that knows who sent each frame (``emb-mesh``: one connection per node,
  :meth:`hil.bus.mesh.MeshBus.id_senders`) makes this exact. The frames alone cannot:
  E2E counter repeats and jumps are also what a fault injector (counter, stuck, babble)
  or a lossy bus produces, so they are counted (``repeated``, ``lost``) but never
  called a conflict.
"""

from __future__ import annotations

import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import can
import cantools

from firmware_model.com_contract import (
    CORNER_CLAMP_FORCE,
    CORNER_MOTOR_STATE,
    DEFAULT_DBC_PATH,
    ECU_STATUS,
    ECU_VOLTAGE_CMD,
    VCU_BRAKE_REQUEST,
    frame_id,
)
from firmware_model.e2e import p02_crc

#: the contract's identifiers, read from the DBC (firmware_model.com_contract)
ID_VOLTAGE = frame_id(ECU_VOLTAGE_CMD)
ID_FORCE = frame_id(CORNER_CLAMP_FORCE)
ID_MOTOR = frame_id(CORNER_MOTOR_STATE)
ID_REQUEST = frame_id(VCU_BRAKE_REQUEST)
ID_STATUS = frame_id(ECU_STATUS)


@dataclass
class FrameCounts:
    """Per-identifier bus statistics."""

    name: str
    frames: int = 0
    crc_errors: int = 0
    lost: int = 0
    repeated: int = 0
    _last_counter: int | None = None

    def update(self, counter: int, crc_ok: bool) -> None:
        self.frames += 1
        if not crc_ok:
            self.crc_errors += 1
            return
        if self._last_counter is not None:
            delta = (counter - self._last_counter) % 16
            if delta == 0:
                self.repeated += 1
            else:
                self.lost += delta - 1
        self._last_counter = counter

    def as_dict(self) -> dict:
        return {
            "name": self.name,
            "frames": self.frames,
            "e2e_crc_errors": self.crc_errors,
            "lost_counter_gaps": self.lost,
            "repeated": self.repeated,
        }


@dataclass
class Trajectory:
    """Per ECU cycle k (raw integers): what the bus carried."""

    voltage_raw: list[int] = field(default_factory=list)
    drive_enable: list[int] = field(default_factory=list)
    force_raw: list[int] = field(default_factory=list)
    request_raw: list[int] = field(default_factory=list)
    # ECU_VoltageCmd k's timestamp as the recorder's bus gave it (s; emb-mesh: its send
    # time), so the differences are the cycles' durations (bench._cycle_anatomy)
    voltage_stamp_s: list[float] = field(default_factory=list)


class BusMonitor:
    """Checks, counts and decodes frames; see the module docstring."""

    def __init__(self, period_s: float = 1e-3, dbc_path: Path = DEFAULT_DBC_PATH) -> None:
        self.period_s = period_s
        self.db = cantools.database.load_file(str(dbc_path), strict=True)
        self.counts: dict[int, FrameCounts] = {}
        self.data_ids: dict[int, tuple[int, ...]] = {}
        for msg in self.db.messages:
            self.counts[msg.frame_id] = FrameCounts(msg.name)
            attr = msg.dbc.attributes.get("E2E_DataIDList") if msg.dbc else None
            if attr is not None and str(attr.value).strip():
                self.data_ids[msg.frame_id] = tuple(int(x, 0) for x in str(attr.value).split())
        self.unknown: Counter[int] = Counter()
        self.voltage_frames: list[bytes] = []
        self.trajectory = Trajectory()
        self.state_history: list[dict] = []
        self.last_voltage_wall_s = 0.0  # perf_counter() when the last one was seen
        self._force_raw = 0
        self._request_raw = 0
        self._clamp_frames = 0
        self._status_names = self._choices(ID_STATUS, "Status_EcuState")
        # contract identifiers sent by more than one node: {"id", "name", "sender_pids"}
        self.bus_conflicts: list[dict] = []

    def _choices(self, frame_id: int, signal: str) -> dict[int, str]:
        sig = self.db.get_message_by_frame_id(frame_id).get_signal_by_name(signal)
        return {int(k): str(v) for k, v in (sig.choices or {}).items()}

    @property
    def voltage_count(self) -> int:
        return len(self.voltage_frames)

    def _decode(self, frame_id: int, data: bytes) -> dict | None:
        try:
            return self.db.decode_message(frame_id, data, scaling=False, decode_choices=False)
        except Exception:  # noqa: BLE001 - a malformed frame is counted, not fatal
            return None

    def on_message(self, msg: can.Message) -> None:
        """Account for one received frame."""
        if msg.is_error_frame or msg.is_remote_frame or msg.is_extended_id:
            self.unknown[msg.arbitration_id] += 1
            return
        fid = msg.arbitration_id
        data = bytes(msg.data)
        counts = self.counts.get(fid)
        if counts is None or len(data) < 2:
            self.unknown[fid] += 1
            return
        ids = self.data_ids.get(fid)
        crc_ok = ids is None or p02_crc(data, ids) == data[0]
        counts.update(data[1] & 0x0F, crc_ok)
        if fid == ID_VOLTAGE:
            self._on_voltage(data, msg.timestamp)
            return
        values = self._decode(fid, data) if crc_ok else None
        if values is None:
            return
        if fid == ID_FORCE:
            self._force_raw = int(values["ClampForce_Measured"])
            self._clamp_frames += 1
        elif fid == ID_REQUEST:
            self._request_raw = int(values["BrakeRequest_ClampForce"])
        elif fid == ID_STATUS:
            state = int(values["Status_EcuState"])
            if not self.state_history or self.state_history[-1]["state_raw"] != state:
                k = max(0, self.voltage_count - 1)
                self.state_history.append(
                    {
                        "cycle": k,
                        "t_s": round(k * self.period_s, 9),
                        "state_raw": state,
                        "state": self._status_names.get(state, str(state)),
                    }
                )

    def _on_voltage(self, data: bytes, timestamp: float) -> None:
        self.voltage_frames.append(data)
        self.last_voltage_wall_s = time.perf_counter()
        values = self._decode(ID_VOLTAGE, data) or {}
        traj = self.trajectory
        traj.voltage_raw.append(int(values.get("VoltageCmd_MotorVoltage", 0)))
        traj.drive_enable.append(int(values.get("VoltageCmd_DriveEnable", 0)))
        traj.force_raw.append(self._force_raw)
        traj.request_raw.append(self._request_raw)
        traj.voltage_stamp_s.append(float(timestamp or 0.0))

    def check_senders(self, id_senders: dict[int, list[int]]) -> list[dict]:
        """Record and return the contract identifiers that more than one node sent:
        ``id_senders`` maps an identifier to the pids of its senders, one entry per node
        (:meth:`hil.bus.mesh.MeshBus.id_senders`)."""
        self.bus_conflicts = [
            {"id": f"0x{fid:03X}", "name": self.counts[fid].name, "sender_pids": list(pids)}
            for fid, pids in sorted(id_senders.items())
            if fid in self.counts and len(pids) > 1
        ]
        return self.bus_conflicts

    def conflict_text(self) -> str | None:
        """The recorded bus conflicts in one line, None when there are none."""
        if not self.bus_conflicts:
            return None
        parts = [f"{c['name']} ({c['id']}) sent by {len(c['sender_pids'])} nodes (pids "
                 f"{', '.join(str(p) for p in c['sender_pids'])})" for c in self.bus_conflicts]
        return "bus conflict: " + "; ".join(parts)

    def frame_summary(self) -> dict:
        out = {f"0x{fid:03X}": c.as_dict() for fid, c in sorted(self.counts.items())}
        if self.unknown:
            out["unknown"] = {f"0x{k:X}": v for k, v in sorted(self.unknown.items())}
        return out
