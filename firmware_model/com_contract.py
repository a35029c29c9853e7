"""The bus contract read from the DBC at start-up: frame layouts and E2E data.

:func:`load_contract` reads ``dbc/emb.dbc`` (or another file) once with cantools in
strict mode and turns every frame into an integer :class:`~firmware_model.frames.FrameLayout`.
It also checks what the COM layer relies on and that a DBC cannot express on its own:

* 11-bit identifiers, DLC <= 8, Intel byte order, offset 0;
* E2E profile 2 layout: a ``*_CRC`` signal at bit 0 (8 bits) and a ``*_Counter`` signal
  at bit 8 (4 bits); a message attribute ``E2E_DataIDList`` with 16 bytes;
* ``GenMsgCycleTime`` > 0 (every frame is cyclic);
* each signal's [min|max] is a whole number of LSBs and fits its bit field.

Anything wrong raises :class:`~firmware_model.errors.InputError` with one line naming
the file and the problem.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from enum import IntEnum
from fractions import Fraction
from functools import lru_cache
from pathlib import Path

from firmware_model.errors import InputError
from firmware_model.frames import MAX_CLASSIC_DLC, MAX_STANDARD_ID, FrameLayout, SignalLayout
from firmware_model.scaling import RawScaling

#: The bus contract as package data: ``firmware_model/dbc/emb.dbc`` is a symlink to the
#: repository's top-level ``dbc/emb.dbc`` (the one real file) and a copy of it in a wheel.
#: Resolved, so in a checkout or an editable install it names ``dbc/emb.dbc`` itself.
DEFAULT_DBC_PATH = (Path(__file__).resolve().parent / "dbc" / "emb.dbc").resolve()
DEFAULT_BAUDRATE = 500_000
MAX_CYCLE_TIME_MS = 65_535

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
        raise InputError(f"{path}: {name}: E2E_DataIDList needs 16 bytes, got {text!r}")
    return ids


def _layout(path: str, message) -> tuple[FrameLayout, dict[tuple[str, str], RawScaling]]:  # type: ignore[no-untyped-def]
    name = message.name
    if message.is_extended_frame or not 0 <= message.frame_id <= MAX_STANDARD_ID:
        raise InputError(f"{path}: {name}: not an 11-bit identifier ({message.frame_id:#x})")
    if getattr(message, "is_fd", False) or not 2 <= message.length <= MAX_CLASSIC_DLC:
        raise InputError(f"{path}: {name}: DLC {message.length} is not classic CAN 2..8")
    if not message.cycle_time or message.cycle_time <= 0:
        raise InputError(f"{path}: {name}: GenMsgCycleTime missing or not positive")
    if message.cycle_time > MAX_CYCLE_TIME_MS:
        raise InputError(f"{path}: {name}: GenMsgCycleTime {message.cycle_time} ms is over {MAX_CYCLE_TIME_MS} ms")
    if len(message.senders) != 1:
        raise InputError(f"{path}: {name}: needs exactly one sender, has {message.senders}")
    signals = []
    scalings: dict[tuple[str, str], RawScaling] = {}
    crc = counter = None
    n_bits = 8 * message.length
    for sig in message.signals:
        where = f"{name}.{sig.name}"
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
        scalings[(name, sig.name)] = RawScaling(
            sig.name, sig.unit or "", float(sig.scale), layout.raw_min, layout.raw_max,
            layout.valid_min, layout.valid_max,
        )
    if crc is None or counter is None:
        raise InputError(f"{path}: {name}: E2E needs a *_CRC signal at 0|8 and a *_Counter at 8|4")
    frame = FrameLayout(
        name=name,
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
        raise InputError(f"{path}: cannot read DBC ({err.strerror or err})") from None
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


MAX_DBC_BYTES = 1_000_000
_SG_FIELD = re.compile(r"^\s*SG_\s.*?:\s*(\d+)\s*\|\s*(\d+)\s*@")
_BO_LINE = re.compile(r"^\s*BO_\s+\d+\s+\S+?\s*:\s*(\d+)")


def _prescan(path: str) -> None:
    """Reject what would make the parser allocate without bound (a 2^32-bit signal,
    a huge DLC, a huge file) before cantools sees it."""
    with open(path, "rb") as fh:
        raw = fh.read(MAX_DBC_BYTES + 1)
    if len(raw) > MAX_DBC_BYTES:
        raise InputError(f"{path}: larger than {MAX_DBC_BYTES} bytes, not a bus contract")
    for lineno, line in enumerate(raw.decode("cp1252", errors="replace").splitlines(), start=1):
        m = _SG_FIELD.match(line)
        if m and (int(m.group(1)) >= 512 or not 1 <= int(m.group(2)) <= 64):
            raise InputError(f"{path}: line {lineno}: signal bit field {m.group(1)}|{m.group(2)} is impossible on CAN")
        m = _BO_LINE.match(line)
        if m and int(m.group(1)) > 64:
            raise InputError(f"{path}: line {lineno}: DLC {m.group(1)} is impossible on CAN")


@lru_cache(maxsize=8)
def _load_cached(path: str, _mtime_ns: int) -> Contract:
    import cantools  # start-up only; the task path never touches cantools

    _prescan(path)
    try:
        db = cantools.database.load_file(path, database_format="dbc", strict=True)
    except Exception as err:  # cantools raises many types; all mean "bad DBC"
        cause = getattr(err, "e_dbc", None) or err  # UnsupportedDatabaseFormatError wraps it
        text = str(cause).strip()
        first = text.splitlines()[0] if text else f"{type(cause).__name__} while parsing"
        raise InputError(f"{path}: not a valid DBC: {first}") from None
    if not db.messages:
        raise InputError(f"{path}: the DBC defines no frames")
    baudrate = DEFAULT_BAUDRATE
    attrs = db.dbc.attributes if db.dbc is not None else {}
    if "Baudrate" in attrs:
        baudrate = int(attrs["Baudrate"].value)
    if not 10_000 <= baudrate <= 1_000_000:
        raise InputError(f"{path}: Baudrate {baudrate} is not a classic CAN bit rate")
    frames = []
    scalings: dict[tuple[str, str], RawScaling] = {}
    for message in db.messages:
        frame, sc = _layout(path, message)
        frames.append(frame)
        scalings.update(sc)
    return Contract(path=path, baudrate=baudrate, frames=tuple(frames), scalings=scalings)
