"""Re-simulating the brake corner from a log: logged voltage in, sensor frames compared.

:func:`replay_into_plant` runs the corner node itself (:class:`hil.nodes.corner.CornerNode`:
a fresh :class:`plant.corner.BrakeCorner` behind :class:`firmware_model.corner_com.CornerCom`)
tick by tick (architecture.md, cycle semantics): tick 0 sends the sensor frames of
cycle 0 from the rest state, every later tick k runs the corner COM on the logged
ECU_VoltageCmd frames of the previous period (E2E, range, driver watchdog), holds
the resulting voltage over that period and packs the sensor frames of cycle k (with
one voltage frame per period, as in lockstep, this is the lockstep node's cycle). Its
CORNER_ClampForce and CORNER_MotorState frames are compared with the logged ones,
frame by frame in order.

Cycles: rule ``sequence`` (default) takes the corner's own CORNER_ClampForce frames
(one per corner cycle) as the cycle marks: the voltage frames logged between the
ClampForce frames of cycles k-1 and k are what the corner applied over
[(k-1) T, k T) before it sent the frames of cycle k (in lockstep exactly the voltage
frame of ECU cycle k-1; in real time whatever reached the corner in that period: none
(the watchdog holds the last command) or two (the newest counts)). Rule ``time``
applies the voltage frames with round(t / 1 ms) = k-1 before sending cycle k (see
:mod:`hil.replay.ecu`).

Real-time logs: the corner samples its bus at its tick, before it integrates and
sends; a voltage frame logged just before the corner's ClampForce may have arrived
after that tick and been applied one period later. The log does not show which, so a
real-time log replays exactly only when no voltage frame was that late (the replay
report says which frames differ). Lockstep logs have no such ambiguity.

Tolerances (:data:`DEFAULT_TOLERANCES_RAW`, in raw LSBs of the DBC signal): the
model is deterministic and the replay runs the same integrator with the same step,
so a replay of a log recorded with the same plant build is bit-identical (0 LSB on
every signal of the lockstep reference logs: tests/hil/replay/test_replay_plant.py).
The tolerance of one LSB on each measured quantity absorbs a rounding flip of the
sensor quantisation when the floating-point result differs in its last bits (another
CPU, numba or libm version, a reworked integrator); a 5 % stiffer pad is still caught
(test_replay_plant). The counter and the driver status must match exactly; the CRC is not
compared (it follows from the other bytes; E2E faults show up in the counter and
in the ECU's replay).

====================  =========  =========  ========================================
signal                LSB        tolerance  why
====================  =========  =========  ========================================
ClampForce_Measured   1 N        1 LSB      quantisation rounding flip
MotorState_Speed      0.1 rad/s  1 LSB      quantisation rounding flip
MotorState_Current    0.01 A     1 LSB      quantisation rounding flip
MotorState_SpindlePos 0.1 um     1 LSB      quantisation rounding flip
*_Counter             1          0          E2E sequence: exact
MotorState_Driver...  1          0          driver state machine: exact
*_CRC                 -          ignored    follows from the payload
====================  =========  =========  ========================================
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

from firmware_model.com_contract import (
    CORNER_CLAMP_FORCE,
    CORNER_MOTOR_STATE,
    ECU_VOLTAGE_CMD,
    load_contract,
)
from firmware_model.errors import InputError
from firmware_model.frames import CanFrame
from hil.logs.reader import CanLog
from hil.nodes.corner import CornerNode
from hil.replay.cycles import PERIOD_S, classify, logged_streams, split_cycles
from hil.replay.report import ReplayReport, StreamFrame, compare_streams, signal_series
from plant.corner import BrakeCorner
from firmware_model.corner_com import CornerCom
from plant.params import PlantParams
from plant.physics import load_checked_params as load_params

PLANT_INPUTS = (ECU_VOLTAGE_CMD,)
PLANT_OUTPUTS = (CORNER_CLAMP_FORCE, CORNER_MOTOR_STATE)

#: allowed |replayed - logged| per signal, raw LSBs (see the module docstring)
DEFAULT_TOLERANCES_RAW: dict[str, int] = {
    "ClampForce_Measured": 1,
    "MotorState_Speed": 1,
    "MotorState_Current": 1,
    "MotorState_SpindlePos": 1,
}
#: signals not compared
IGNORED_SIGNALS = ("ClampForce_CRC", "MotorState_CRC")


def parse_tolerances(items: Sequence[str]) -> dict[str, int]:
    """``["ClampForce_Measured=3"]`` -> the defaults updated with these (raw LSBs >= 0)."""
    out = dict(DEFAULT_TOLERANCES_RAW)
    contract = load_contract()
    known = {
        sig.name
        for name in PLANT_OUTPUTS
        for sig in contract.frame(name).signals
        if sig.name not in IGNORED_SIGNALS
    }
    for item in items:
        name, sep, value = item.partition("=")
        name = name.strip()
        if not sep or name not in known:
            raise InputError(
                f"--tolerance {item!r}: expected SIGNAL=LSB with SIGNAL one of "
                f"{', '.join(sorted(known))}"
            )
        try:
            lsb = int(value)
        except ValueError:
            raise InputError(f"--tolerance {item!r}: LSB must be a whole number") from None
        if lsb < 0:
            raise InputError(f"--tolerance {item!r}: LSB must be >= 0")
        out[name] = lsb
    return out


def replay_into_plant(
    log: CanLog,
    *,
    params: PlantParams | None = None,
    params_path: str | Path | None = None,
    dbc_path: str | Path | None = None,
    cycle_rule: str = "sequence",
    tolerances_raw: Mapping[str, int] | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> ReplayReport:
    """Feed ``log``'s voltage frames into a fresh corner and compare its sensor frames.

    ``progress(tick, ticks)`` is called after every corner cycle.
    """
    if cycle_rule not in ("sequence", "time"):
        raise InputError(f"--cycle-rule {cycle_rule}: the plant replay knows sequence and time "
                         "(aligned is for --into ecu)")
    contract = load_contract(dbc_path)
    contract.require((ECU_VOLTAGE_CMD, CORNER_CLAMP_FORCE, CORNER_MOTOR_STATE))
    if params is None:
        params = load_params(params_path)
    tolerances = dict(DEFAULT_TOLERANCES_RAW if tolerances_raw is None else tolerances_raw)
    frames, skipped = classify(log, contract, PLANT_INPUTS, PLANT_OUTPUTS)
    voltage = contract.frame(ECU_VOLTAGE_CMD)
    out_layouts = [contract.frame(n) for n in PLANT_OUTPUTS]
    force_id = contract.frame(CORNER_CLAMP_FORCE).frame_id
    split = split_cycles(frames, mark_id=force_id, input_ids={voltage.frame_id},
                         rule=cycle_rule, output_lag=0)
    n_ticks = len(split.inputs)
    if n_ticks == 0 or not any(f.arbitration_id == voltage.frame_id for f in frames):
        raise InputError(
            f"{log.path}: no {CORNER_CLAMP_FORCE} and {ECU_VOLTAGE_CMD} frames in the log: "
            "nothing to drive the plant with and compare it against"
        )
    # sequence: tick k applies the voltage frames logged before the corner's own
    # CORNER_ClampForce of cycle k; time: those of ECU cycle k-1 (round(t / T) = k-1)
    lag = 0 if cycle_rule == "sequence" else 1
    unused = split.inputs[0] if lag == 0 else split.inputs[-1]
    skipped["not applied (before the first or after the last tick)"] = len(unused) + split.not_fed

    node = CornerNode(BrakeCorner(params), CornerCom(contract=contract), cycles=n_ticks,
                      period_s=PERIOD_S)
    actual: dict[int, list[StreamFrame]] = {layout.frame_id: [] for layout in out_layouts}

    def record(cycle: int, sent: list[CanFrame]) -> None:
        for frame in sent:
            actual[frame.arbitration_id].append(StreamFrame(frame.data, None, cycle))

    record(0, node.tick([]))  # tick 0 only sends (the corner node ignores what came before it)
    fed = 0
    for k in range(1, n_ticks):
        rx = [CanFrame(f.arbitration_id, f.data) for f in split.inputs[k - lag]]
        fed += len(rx)
        record(k, node.tick(rx))
        if progress is not None:
            progress(k + 1, n_ticks)

    expected = logged_streams(frames, out_layouts, split)
    report = ReplayReport(
        mode="plant", log=log.summary(), cycle_rule=cycle_rule, cycles=n_ticks,
        frames_fed=fed, skipped=skipped,
        tolerances={"raw_lsb": tolerances, "ignored": list(IGNORED_SIGNALS),
                    "other signals": "exact"},
    )
    for layout in out_layouts:
        stats, mismatches = compare_streams(
            layout, contract, expected[layout.frame_id], actual[layout.frame_id],
            tolerances_raw=tolerances, ignore=IGNORED_SIGNALS,
            log_ended_at_cycle=n_ticks,
        )
        report.add(layout.name, stats, mismatches)
    force, motor = out_layouts
    report.series = [
        signal_series(force, contract, expected[force.frame_id], actual[force.frame_id],
                      "ClampForce_Measured",
                      tolerance_lsb=tolerances.get("ClampForce_Measured", 0)),
        *(signal_series(motor, contract, expected[motor.frame_id], actual[motor.frame_id], sig,
                        tolerance_lsb=tolerances.get(sig, 0))
          for sig in ("MotorState_Speed", "MotorState_Current")),
    ]
    return report
