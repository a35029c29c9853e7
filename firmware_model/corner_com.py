"""The corner's side of the bus contract: driver watchdog and sensor frames.

A pure class (no bus, no clock). One corner cycle k, in the order of the cycle
semantics of docs/architecture.md:

1. ``transmit(readings)`` packs the sensor frames for t = k T: CORNER_ClampForce every
   cycle and CORNER_MotorState when k % 10 == 0 (k counts the calls, from 0).
2. (the ECU runs its cycle k)
3. ``receive(rx_frames)`` takes the ECU_VoltageCmd frames of cycle k and returns the raw
   voltage (0.01 V) the motor driver applies over [k T, (k+1) T).

Voltage frames are checked exactly like the ECU checks its inputs: receive rate
(``rx_burst_frames``, the COM leaky bucket of :mod:`firmware_model.com` step 0: a
babbler on the command ID gets no frame of its cycle used), E2E profile 2, DLC, range
of every signal (|voltage| <= 24 V). Driver states (the DBC's DriverStatus):

* INIT: no valid command since power-on -> 0 V;
* ACTIVE: the last valid command has DriveEnable = 1 -> its voltage;
* DISABLED: the last valid command has DriveEnable = 0 -> 0 V;
* WATCHDOG: no valid command for ``watchdog_cycles`` (3) consecutive cycles, counted
  from power-on as from any valid command -> 0 V; cycles 1..2 without a valid command
  hold the last valid one (0 V in INIT). It leaves WATCHDOG after ``recovery_frames``
  (3) consecutive valid commands. (After such a gap the E2E check first reports SYNC
  twice, so the driver drives again on the 5th frame.)
* FAULT: ``driver_fault`` set (fault injection / a detected driver fault) -> 0 V; it
  leaves FAULT, once cleared, like WATCHDOG: after ``recovery_frames`` consecutive
  valid commands received after the fault cleared (those during it do not count).

A stop always wins: when any command of the cycle with a right CRC, length and range
says DriveEnable = 0, usable or refused for its counter alone (REPEATED, WRONGSEQUENCE,
SYNC), the motor goes to 0 V in that cycle, whatever else arrived with it (the first
frames of an ECU after its reset; a babbler's random frame that happens to pass the
checks beside the ECU's genuine 0 V command). A frame refused for its counter never
makes the motor drive.

CORNER_MotorState reports the driver status of its cycle, except that no episode is
lost between two reports: if the driver was in FAULT in any cycle since the previous
MotorState, the frame says FAULT; else, if the watchdog tripped since then, WATCHDOG. So the ECU sees every
episode of lost commands, even one that ends before the next report, and one episode
that lasts across a report is still one episode (it is not reported again after it).

Sensor packing: physical SI values -> raw with :meth:`RawScaling.physical_to_raw`
(round half away from zero, as scaling.py), then saturated to the signal's valid
range (the sensor's measuring range), so the corner never sends an out-of-range value.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, fields
from typing import Protocol

from firmware_model.com import Com
from firmware_model.com_contract import (
    CORNER_CLAMP_FORCE,
    CORNER_MOTOR_STATE,
    ECU_VOLTAGE_CMD,
    Contract,
    DriverStatus,
    load_contract,
)
from firmware_model.errors import InputError
from firmware_model.fixedpoint import saturate
from firmware_model.frames import CanFrame
from firmware_model.scaling import CLAMP_FORCE, VOLTAGE, RawScaling

_M_TO_MM = 1000.0
_CYCLE_CAP = 1_000_000


class SensorReadingsLike(Protocol):
    """What the corner packs (plant.sensors.SensorReadings has these, SI units)."""

    clamp_force_n: float
    motor_speed_rad_s: float
    motor_current_a: float
    spindle_position_m: float


@dataclass(frozen=True)
class CornerComConfig:
    """Driver watchdog calibration, in corner cycles (1 ms)."""

    watchdog_cycles: int = 3
    recovery_frames: int = 3
    motor_state_period_cycles: int = 10
    rx_burst_frames: int = 3  # receive-rate check on ECU_VoltageCmd, as the ECU's inputs

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise InputError(f"CornerComConfig.{f.name}: positive integer expected, got {value!r}")


def _to_valid_raw(scaling: RawScaling, value: float) -> int:
    return saturate(scaling.physical_to_raw(value), scaling.valid_min, scaling.valid_max)


class CornerCom:
    """The corner's COM: validates ECU_VoltageCmd, runs the driver watchdog, packs sensors."""

    def __init__(self, config: CornerComConfig | None = None, contract: Contract | None = None) -> None:
        self.config = config if config is not None else CornerComConfig()
        self.contract = contract if contract is not None else load_contract()
        self.contract.require((ECU_VOLTAGE_CMD, CORNER_CLAMP_FORCE, CORNER_MOTOR_STATE))
        c = self.contract
        self._speed = c.scaling(CORNER_MOTOR_STATE, "MotorState_Speed")
        self._current = c.scaling(CORNER_MOTOR_STATE, "MotorState_Current")
        self._spindle_mm = c.scaling(CORNER_MOTOR_STATE, "MotorState_SpindlePos")
        self.reset()

    def reset(self) -> None:
        """Power-on: driver INIT at 0 V, cycle 0, fresh E2E state."""
        self._com = Com(
            self.contract,
            rx_timeouts={ECU_VOLTAGE_CMD: self.config.watchdog_cycles},
            tx=(CORNER_CLAMP_FORCE, CORNER_MOTOR_STATE),
            rx_burst_frames={ECU_VOLTAGE_CMD: self.config.rx_burst_frames},
        )
        self.cycle = 0
        self.driver_status = DriverStatus.INIT
        self.driver_fault = False
        self.voltage_raw = 0
        self._cmd_enable = 0
        self._cmd_voltage_raw = 0
        self._valid_run = 0
        self.watchdog_trips = 0
        self._watchdog_since_report = False  # a watchdog trip since the last MotorState
        self._fault_since_report = False  # a driver FAULT cycle since the last MotorState
        self._rx_cycles = 0  # receive cycles since power-on (saturating)
        self.last_rx = None

    @property
    def voltage_v(self) -> float:
        """The voltage the driver applies now, in V (the plant's float edge)."""
        return VOLTAGE.to_physical(self.voltage_raw)

    # ------------------------------------------------------------------ sensors out
    def transmit(self, readings: SensorReadingsLike) -> list[CanFrame]:
        """Sensor frames of this corner cycle (ClampForce; MotorState every 10th)."""
        frames = [
            self._com.transmit(
                CORNER_CLAMP_FORCE, {"ClampForce_Measured": _to_valid_raw(CLAMP_FORCE, readings.clamp_force_n)}
            )
        ]
        if self.cycle % self.config.motor_state_period_cycles == 0:
            frames.append(
                self._com.transmit(
                    CORNER_MOTOR_STATE,
                    {
                        "MotorState_DriverStatus": int(self.reported_status()),
                        "MotorState_Speed": _to_valid_raw(self._speed, readings.motor_speed_rad_s),
                        "MotorState_Current": _to_valid_raw(self._current, readings.motor_current_a),
                        "MotorState_SpindlePos": _to_valid_raw(
                            self._spindle_mm, readings.spindle_position_m * _M_TO_MM
                        ),
                    },
                )
            )
            self._watchdog_since_report = self._fault_since_report = False
        self.cycle += 1
        return frames

    def reported_status(self) -> DriverStatus:
        """The status the next CORNER_MotorState carries: FAULT when the driver was in
        FAULT in any cycle since the previous report, else WATCHDOG when the watchdog
        tripped since then, else the driver status now."""
        if self._fault_since_report:
            return DriverStatus.FAULT
        if self._watchdog_since_report:
            return DriverStatus.WATCHDOG
        return self.driver_status

    # ------------------------------------------------------------------ command in
    def receive(self, rx_frames: Sequence[CanFrame]) -> int:
        """Process this cycle's voltage commands; returns the raw voltage to apply."""
        rx = self._com.receive(rx_frames)[ECU_VOLTAGE_CMD]
        self.last_rx = rx
        self._rx_cycles = min(self._rx_cycles + 1, _CYCLE_CAP)
        if rx.values is not None:
            self._cmd_enable = rx.values["VoltageCmd_DriveEnable"]
            self._cmd_voltage_raw = rx.values["VoltageCmd_MotorVoltage"]
            self._valid_run += 1
        elif rx.invalid_frame or rx.timed_out:
            self._valid_run = 0
        status = self.driver_status
        if self.driver_fault:
            status = DriverStatus.FAULT
            self._valid_run = 0  # the recovery run starts once the fault has cleared
            self._fault_since_report = True
        elif status in (DriverStatus.WATCHDOG, DriverStatus.FAULT):
            if self._valid_run >= self.config.recovery_frames:
                status = self._commanded_status()
            else:
                status = DriverStatus.WATCHDOG
        elif status == DriverStatus.INIT:
            if rx.values is not None:
                status = self._commanded_status()
            elif self._rx_cycles >= self.config.watchdog_cycles:  # silent since power-on
                status = self._trip()
        elif rx.timed_out:
            status = self._trip()
        else:
            status = self._commanded_status()
        stop = any(v["VoltageCmd_DriveEnable"] == 0 for v in rx.crc_valid_values)
        if stop:  # a CRC-valid "stop" this cycle, even one refused for its counter
            self._cmd_enable = 0
            self._cmd_voltage_raw = 0
            if status == DriverStatus.ACTIVE:
                status = DriverStatus.DISABLED
        self.driver_status = status
        self.voltage_raw = self._cmd_voltage_raw if status == DriverStatus.ACTIVE else 0
        return self.voltage_raw

    def _trip(self) -> DriverStatus:
        """The watchdog trips: WATCHDOG, counted, and reported in the next MotorState."""
        self.watchdog_trips += 1
        self._watchdog_since_report = True
        return DriverStatus.WATCHDOG

    def _commanded_status(self) -> DriverStatus:
        return DriverStatus.ACTIVE if self._cmd_enable else DriverStatus.DISABLED
