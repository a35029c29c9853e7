"""Test vectors of the C firmware from CAN logs: per task cycle, the frames the Python
model's replay feeds the ECU task and the frames the model sends.

Which logged input frames belong to which cycle is the replay's rule
(:mod:`hil.replay.ecu`, :mod:`hil.replay.cycles`): ``sequence`` and ``time`` split the
log; ``aligned`` (real-time logs) is the sequence split with the replay's search for
the cycle each input was sampled in (:class:`hil.replay.ecu._Aligner`; cycle k consumes
the first ``fed[k]`` frames of the carried-over and new inputs, the rest are carried
to k+1). Within a cycle the frames go in identifier order, as the ECU node and the
replay feed them. The expected frames are those of a fresh
:class:`firmware_model.ecu.EcuTask` (shipped fixed-point table, default configuration:
what ``ECU_DEFAULT_PARAMS`` holds) stepped through those cycles.

A reference log (can/logs/manifest.json) is split with the rule the manifest pins for
it; any other log with ``sequence`` unless a rule is given.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from firmware_model.com_contract import ECU_VOLTAGE_CMD, load_contract
from firmware_model.ecu import ECU_INPUTS, ECU_OUTPUTS, EcuTask
from firmware_model.frames import CanFrame
from firmware_model.controllers import make_ecu_controller
from hil.logs.reader import LoggedFrame, read_log
from hil.replay.cycles import classify, split_cycles
from hil.replay.ecu import _Aligner
from hil.replay.reference_logs import reference_logs

CYCLE_RULES = ("sequence", "time", "aligned")


@dataclass(frozen=True)
class LogVectors:
    """The cycles of one log: rx frames in, the model's tx frames out."""

    log: Path
    cycle_rule: str
    rx: list[list[CanFrame]]
    expected_tx: list[list[CanFrame]]


def _in_id_order(frames: Sequence[LoggedFrame]) -> list[CanFrame]:
    return [CanFrame(f.arbitration_id, f.data) for f in sorted(frames, key=lambda f: f.arbitration_id)]


def reference_rule(path: Path) -> str | None:
    """The ECU cycle rule the manifest pins for ``path``, or None (not a reference log)."""
    for entry, ref in reference_logs():
        if ref.resolve() == path.resolve():
            return str(entry["ecu_cycle_rule"])
    return None


def log_vectors(path: Path, cycle_rule: str | None = None,
                dbc_path: Path | None = None) -> LogVectors:
    """The vectors of ``path`` (InputError for a log that is not readable or has no
    ECU_VoltageCmd frame)."""
    rule = cycle_rule or reference_rule(path) or "sequence"
    log = read_log(path)
    contract = load_contract(dbc_path)
    contract.require()
    frames, _skipped = classify(log, contract, ECU_INPUTS, ECU_OUTPUTS)
    mark = contract.frame(ECU_VOLTAGE_CMD).frame_id
    input_ids = {contract.frame(n).frame_id for n in ECU_INPUTS}
    split = split_cycles(frames, mark_id=mark, input_ids=input_ids,
                         rule="sequence" if rule == "aligned" else rule)
    if rule == "aligned":
        _outs, fed, _left = _Aligner(frames, split, mark, input_ids).run(
            EcuTask(make_ecu_controller(), None, contract))
        rx, carry = [], []
        for k, inputs in enumerate(split.inputs):
            queue = carry + inputs
            rx.append(_in_id_order(queue[:fed[k]]))
            carry = queue[fed[k]:]
    else:
        rx = [_in_id_order(inputs) for inputs in split.inputs]
    if not rx:
        from firmware_model.errors import InputError

        raise InputError(f"{path}: no {ECU_VOLTAGE_CMD} frame: no ECU cycle to test")
    task = EcuTask(make_ecu_controller(), None, contract)
    return LogVectors(log=path, cycle_rule=rule, rx=rx, expected_tx=[task.step(c) for c in rx])


def random_vectors(cycles: int, seed: int) -> LogVectors:
    """About ``cycles`` cycles of seeded random receive traffic
    (:func:`firmware_model.ecu_c_check.random_traffic`) and the model's frames for them;
    ``log`` names the set (``random:CYCLES:SEED``)."""
    from firmware_model.ecu_c_check import random_traffic

    rx = random_traffic(cycles, seed)
    task = EcuTask(make_ecu_controller())
    return LogVectors(log=Path(f"random:{cycles}:{seed}"), cycle_rule=f"seed {seed}", rx=rx,
                      expected_tx=[task.step(c) for c in rx])
