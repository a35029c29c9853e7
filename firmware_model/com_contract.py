"""The bus contract read from the DBC at start-up: frame layouts and E2E data.

:func:`load_contract` reads ``dbc/emb.dbc`` (or another file) once with cantools in
strict mode and turns every frame into an integer :class:`~firmware_model.frames.FrameLayout`.
It also checks what the COM layer relies on and that a DBC cannot express on its own:

* one frame per identifier and per name (cantools' strict mode only logs a warning
  for either and keeps both frames, one of them shadowed in its lookup tables);
* 11-bit identifiers, DLC <= 8, Intel byte order, offset 0;
* signals inside the DLC and not overlapping (cantools' strict mode raises for both;
  the message names the signals and the frame);
* E2E profile 2: ``E2E_Profile "P02"``, a ``*_CRC`` signal at bit 0 (8 bits) and a
  ``*_Counter`` signal at bit 8 (4 bits); a message attribute ``E2E_DataIDList`` with
  16 bytes;
* ``GenMsgCycleTime`` a whole number of ms > 0 (every frame is cyclic, scheduled by
  the 1 ms ECU task) and a multiple of the ECU_VoltageCmd cycle (the task period,
  :func:`period_cycles`);
* each signal's [min|max] is a whole number of LSBs and fits its bit field;
* nothing else cantools warns about while parsing (its warnings become errors).

Anything wrong raises :class:`~firmware_model.errors.InputError` with one line naming
the file and the problem. Text taken from the file (names, attribute strings, parser
messages) and the path are passed through :func:`firmware_model.dbc_parse.printable`:
no control character or terminal escape sequence of a file reaches an error line.

:func:`check_e2e_lengths` (``emb-hil dbc check``) also compares each frame's DLC with
the E2E length the DBC declares for it. It is not part of loading, so that a what-if
copy of the contract with another DLC still loads (e.g. for its bus load).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from enum import IntEnum
from fractions import Fraction
from functools import lru_cache
from pathlib import Path

from firmware_model.dbc_parse import check_unique, parse, printable
from firmware_model.errors import InputError
from firmware_model.frames import (
    MAX_CLASSIC_DLC,
    MAX_STANDARD_ID,
    FrameLayout,
    SignalLayout,
)
from firmware_model.scaling import RawScaling

#: The bus contract as package data: ``firmware_model/dbc/emb.dbc`` is a symlink to the
#: repository's top-level ``dbc/emb.dbc`` (the one real file) and a copy of it in a wheel.
#: Resolved, so in a checkout or an editable install it names ``dbc/emb.dbc`` itself.
DEFAULT_DBC_PATH = (Path(__file__).resolve().parent / "dbc" / "emb.dbc").resolve()
DEFAULT_BAUDRATE = 500_000
MAX_CYCLE_TIME_MS = 65_535
TASK_PERIOD_MS = 1     # the ECU task: every GenMsgCycleTime is a whole number of its periods
E2E_PROFILE = "P02"    # the one E2E profile the COM layer implements (firmware_model/e2e.py)

# frame names of the contract (architecture.md)
ECU_VOLTAGE_CMD = "ECU_VoltageCmd"
CORNER_CLAMP_FORCE = "CORNER_ClampForce"
CORNER_MOTOR_STATE = "CORNER_MotorState"
VCU_BRAKE_REQUEST = "VCU_BrakeRequest"
ECU_STATUS = "ECU_Status"
CONTRACT_FRAMES = (ECU_VOLTAGE_CMD, CORNER_CLAMP_FORCE, CORNER_MOTOR_STATE, VCU_BRAKE_REQUEST, ECU_STATUS)


class EcuState(IntEnum):
    """Value table of ECU_Status.Status_EcuState (docs/contract.md has the machine)."""

    INIT = 0
    READY = 1
    ACTIVE = 2
    DEGRADED = 3
    FAULT = 4


class DriverStatus(IntEnum):
    """Value table of CORNER_MotorState.MotorState_DriverStatus."""

    INIT = 0  # no valid voltage command received yet: 0 V
    ACTIVE = 1  # applying the commanded voltage
    WATCHDOG = 2  # no valid command for the watchdog time: 0 V until a run of valid frames
    DISABLED = 3  # valid command with DriveEnable = 0: 0 V
    FAULT = 4  # driver fault (e.g. injected): 0 V


#: the enumerations above, keyed by (frame, signal), cross-checked against the DBC
VALUE_TABLES: dict[tuple[str, str], type[IntEnum]] = {
    (ECU_STATUS, "Status_EcuState"): EcuState,
    (CORNER_MOTOR_STATE, "MotorState_DriverStatus"): DriverStatus,
}


@dataclass(frozen=True)
class Contract:
    """All frames of one DBC, by name and by identifier, plus bus attributes."""

    path: str
    baudrate: int
    frames: tuple[FrameLayout, ...]
    scalings: dict[tuple[str, str], RawScaling]

    def frame(self, name: str) -> FrameLayout:
        for layout in self.frames:
            if layout.name == name:
                return layout
        raise InputError(f"{self.path}: no frame named {name}")

    def by_id(self) -> dict[int, FrameLayout]:
        return {f.frame_id: f for f in self.frames}

    def scaling(self, frame: str, signal: str) -> RawScaling:
        """The signal's raw <-> physical mapping in the DBC's unit (lsb = DBC factor)."""
        try:
            return self.scalings[(frame, signal)]
        except KeyError:
            raise InputError(f"{self.path}: no signal {frame}.{signal}") from None

    def require(self, names: tuple[str, ...] = CONTRACT_FRAMES) -> None:
        """Raise InputError unless every named frame exists."""
        for name in names:
            self.frame(name)


def _exact(value: float) -> Fraction:
    return Fraction(repr(float(value)))


def _raw_limit(path: str, where: str, value: float, scale: float) -> int:
    ratio = _exact(value) / _exact(scale)
    if ratio.denominator != 1:
        raise InputError(f"{path}: {where}: range limit {value} is not a whole number of LSBs ({scale})")
    return int(ratio)


def _data_id_list(path: str, name: str, message) -> tuple[int, ...]:  # type: ignore[no-untyped-def]
    attrs = message.dbc.attributes if message.dbc is not None else {}
    attr = attrs.get("E2E_DataIDList")
    text = "" if attr is None else str(attr.value)
    try:
        ids = tuple(int(tok, 0) for tok in text.replace(",", " ").split())
    except ValueError:
        raise InputError(f"{path}: {name}: E2E_DataIDList is not a list of integers") from None
    if len(ids) != 16 or any(not 0 <= d <= 0xFF for d in ids):
        raise InputError(f"{path}: {name}: E2E_DataIDList needs 16 bytes, got '{printable(text)}'")
    return ids


def _layout(path: str, message) -> tuple[FrameLayout, dict[tuple[str, str], RawScaling]]:  # type: ignore[no-untyped-def]
    """One frame's layout; ``path`` is the (printable) file name for the messages."""
    name = printable(message.name)
    if message.is_extended_frame or not 0 <= message.frame_id <= MAX_STANDARD_ID:
        raise InputError(f"{path}: {name}: not an 11-bit identifier ({message.frame_id:#x})")
    if getattr(message, "is_fd", False) or not 2 <= message.length <= MAX_CLASSIC_DLC:
        raise InputError(f"{path}: {name}: DLC {message.length} is not classic CAN 2..8")
    attrs = message.dbc.attributes if message.dbc is not None else {}
    cycle = message.cycle_time
    if not cycle or cycle <= 0:
        given = (f"{printable(attrs['GenMsgCycleTime'].value)} ms is not positive"
                 if "GenMsgCycleTime" in attrs else "missing")
        raise InputError(f"{path}: {name}: GenMsgCycleTime {given}: every frame of the contract "
                         "is cyclic")
    if cycle > MAX_CYCLE_TIME_MS:
        raise InputError(f"{path}: {name}: GenMsgCycleTime {cycle} ms is over {MAX_CYCLE_TIME_MS} ms")
    if cycle != int(cycle):
        raise InputError(f"{path}: {name}: GenMsgCycleTime {cycle} ms is not a multiple of the "
                         f"{TASK_PERIOD_MS} ms ECU task")
    if len(message.senders) != 1:
        raise InputError(f"{path}: {name}: needs exactly one sender, has {printable(message.senders)}")
    profile = attrs["E2E_Profile"].value if "E2E_Profile" in attrs else ""
    if profile != E2E_PROFILE:
        raise InputError(f"{path}: {name}: E2E_Profile is '{printable(profile)}', the COM layer "
                         f"implements '{E2E_PROFILE}' only")
    signals = []
    scalings: dict[tuple[str, str], RawScaling] = {}
    crc = counter = None
    n_bits = 8 * message.length
    for sig in message.signals:
        where = f"{name}.{printable(sig.name)}"
        if sig.byte_order != "little_endian":
            raise InputError(f"{path}: {where}: only Intel (little-endian) signals are supported")
        if not (1 <= sig.length <= 64 and 0 <= sig.start and sig.start + sig.length <= n_bits):
            raise InputError(f"{path}: {where}: bit field {sig.start}|{sig.length} outside the {message.length}-byte frame")
        numbers = (sig.scale, sig.offset, sig.minimum, sig.maximum)
        if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in numbers if v is not None):
            raise InputError(f"{path}: {where}: factor, offset and range must be finite numbers")
        if sig.offset != 0:
            raise InputError(f"{path}: {where}: offset must be 0 (raw = physical / factor)")
        if sig.is_multiplexer or sig.multiplexer_ids:
            raise InputError(f"{path}: {where}: multiplexed signals are not supported")
        if sig.is_float or sig.scale <= 0:
            raise InputError(f"{path}: {where}: needs an integer raw value and a positive factor")
        lo = sig.minimum if sig.minimum is not None else None
        hi = sig.maximum if sig.maximum is not None else None
        if lo is None or hi is None:
            raise InputError(f"{path}: {where}: [min|max] range missing")
        layout = SignalLayout(
            name=sig.name,
            start_bit=sig.start,
            length=sig.length,
            is_signed=sig.is_signed,
            valid_min=_raw_limit(path, where, lo, sig.scale),
            valid_max=_raw_limit(path, where, hi, sig.scale),
            choices={int(k): str(v) for k, v in (sig.choices or {}).items()},
        )
        if not layout.raw_min <= layout.valid_min <= layout.valid_max <= layout.raw_max:
            raise InputError(f"{path}: {where}: range [{lo}|{hi}] does not fit the {sig.length}-bit field")
        if sig.name.endswith("_CRC"):
            if (sig.start, sig.length, sig.is_signed) != (0, 8, False):
                raise InputError(f"{path}: {where}: E2E P02 CRC must be unsigned 0|8")
            crc = sig.name
        if sig.name.endswith("_Counter"):
            if (sig.start, sig.length, sig.is_signed) != (8, 4, False):
                raise InputError(f"{path}: {where}: E2E P02 counter must be unsigned 8|4")
            counter = sig.name
        signals.append(layout)
        scalings[(message.name, sig.name)] = RawScaling(
            sig.name, sig.unit or "", float(sig.scale), layout.raw_min, layout.raw_max,
            layout.valid_min, layout.valid_max,
        )
    if crc is None or counter is None:
        raise InputError(f"{path}: {name}: E2E needs a *_CRC signal at 0|8 and a *_Counter at 8|4")
    frame = FrameLayout(
        name=message.name,
        frame_id=message.frame_id,
        dlc=message.length,
        cycle_time_ms=int(message.cycle_time),
        sender=message.senders[0],
        signals=tuple(signals),
        data_id_list=_data_id_list(path, name, message),
        crc_signal=crc,
        counter_signal=counter,
    )
    return frame, scalings


def load_contract(dbc_path: str | Path | None = None) -> Contract:
    """Read and check a DBC (default ``dbc/emb.dbc``); cached per resolved path."""
    path = Path(dbc_path) if dbc_path is not None else DEFAULT_DBC_PATH
    try:
        resolved = path.resolve(strict=True)
    except OSError as err:
        raise InputError(f"{printable(path)}: cannot read DBC ({printable(err.strerror or err)})") from None
    return _load_cached(str(resolved), resolved.stat().st_mtime_ns)


def frame_id(name: str, dbc_path: str | Path | None = None) -> int:
    """The 11-bit identifier of frame ``name`` in the contract (default DBC)."""
    return load_contract(dbc_path).frame(name).frame_id


def period_cycles(name: str, dbc_path: str | Path | None = None) -> int:
    """ECU task cycles per period of frame ``name``: its ``GenMsgCycleTime`` over that of
    ECU_VoltageCmd, which the ECU sends once per task cycle (1 for the 1 ms frames,
    10 for the 10 ms frames of the default DBC)."""
    contract = load_contract(dbc_path)
    task_ms = contract.frame(ECU_VOLTAGE_CMD).cycle_time_ms
    return max(1, contract.frame(name).cycle_time_ms // task_ms)


def frame_ids(dbc_path: str | Path | None = None) -> dict[str, int]:
    """Frame name -> 11-bit identifier, for every frame of the contract."""
    return {layout.name: layout.frame_id for layout in load_contract(dbc_path).frames}


def _check_cycles(where: str, frames: list[FrameLayout]) -> None:
    """Every frame's cycle a whole number of ECU_VoltageCmd cycles (the task period)."""
    task = next((f for f in frames if f.name == ECU_VOLTAGE_CMD), None)
    if task is None:
        return  # Contract.require names the missing frame
    for frame in frames:
        if frame.cycle_time_ms % task.cycle_time_ms:
            raise InputError(
                f"{where}: {printable(frame.name)}: GenMsgCycleTime {frame.cycle_time_ms} ms is not a "
                f"multiple of the {ECU_VOLTAGE_CMD} cycle ({task.cycle_time_ms} ms, the ECU task period)")


@lru_cache(maxsize=8)
def _load_cached(path: str, _mtime_ns: int) -> Contract:
    where = printable(path)
    db, warnings = parse(path, _mtime_ns, TASK_PERIOD_MS)
    if not db.messages:
        raise InputError(f"{where}: the DBC defines no frames")
    check_unique(where, db.messages)
    baudrate = DEFAULT_BAUDRATE
    attrs = db.dbc.attributes if db.dbc is not None else {}
    if "Baudrate" in attrs:
        baudrate = int(attrs["Baudrate"].value)
    if not 10_000 <= baudrate <= 1_000_000:
        raise InputError(f"{where}: Baudrate {baudrate} is not a classic CAN bit rate")
    frames = []
    scalings: dict[tuple[str, str], RawScaling] = {}
    for message in db.messages:
        frame, sc = _layout(where, message)
        frames.append(frame)
        scalings.update(sc)
    _check_cycles(where, frames)
    if warnings:
        raise InputError(f"{where}: cantools warns: {warnings[0]}")
    return Contract(path=path, baudrate=baudrate, frames=tuple(frames), scalings=scalings)


_CRC_SPAN = re.compile(r"over\s+bytes\s+1\s*\.\.\s*(\d+)", re.IGNORECASE)


def check_e2e_lengths(dbc_path: str | Path | None = None) -> None:
    """Raise InputError unless every frame's DLC is the E2E length the DBC declares.

    Profile 2 protects bytes 1..DLC-1 (CRC in byte 0). A DBC has no standard E2E
    length field; it is declared by a frame attribute ``E2E_DataLength`` (bits, as
    AUTOSAR's E2EP02Config DataLength) and/or the CRC signal's comment ("CRC-8H2F over
    bytes 1..3", the form of dbc/emb.dbc). Each declaration present must match.
    """
    contract = load_contract(dbc_path)
    where = printable(contract.path)
    db, _ = parse(contract.path, Path(contract.path).stat().st_mtime_ns, TASK_PERIOD_MS)
    for message in db.messages:
        name, dlc = printable(message.name), message.length
        attrs = message.dbc.attributes if message.dbc is not None else {}
        if "E2E_DataLength" in attrs:
            bits = attrs["E2E_DataLength"].value
            if bits != 8 * dlc:
                raise InputError(f"{where}: {name}: DLC {dlc} but E2E_DataLength {printable(bits)} bits "
                                 f"(profile 2 protects the whole frame: {8 * dlc} bits)")
        for sig in message.signals:
            if not sig.name.endswith("_CRC"):
                continue
            m = _CRC_SPAN.search(str(sig.comment or ""))
            if m and int(m.group(1)) != dlc - 1:
                raise InputError(f"{where}: {name}: DLC {dlc} but the comment of {printable(sig.name)} "
                                 f"declares the E2E CRC over bytes 1..{m.group(1)} (DLC "
                                 f"{int(m.group(1)) + 1}); profile 2 covers bytes 1..{dlc - 1}")
