"""Re-simulating the ECU from a log: logged inputs in, outputs compared frame by frame.

:func:`replay_into_ecu` feeds the logged VCU_BrakeRequest, CORNER_ClampForce and
CORNER_MotorState frames into a fresh :class:`firmware_model.ecu.EcuTask` (default:
the shipped fixed-point controller) cycle by cycle and compares the ECU_VoltageCmd
and ECU_Status frames it sends with the logged ones, byte for byte
(:mod:`hil.replay.report`).

Which logged frames belong to task cycle k is a *cycle rule*
(:data:`hil.replay.cycles.CYCLE_RULES`, described there; the marks are the ECU's
ECU_VoltageCmd frames):

``sequence`` (default) cycle k's inputs are the input frames logged after the voltage
             frame of cycle k-1 and before that of cycle k: the rule the lockstep ECU
             node itself applies ("every frame that arrives after the ECU sent
             ECU_VoltageCmd of cycle k-1 belongs to cycle k"). Input frames after
             the last voltage frame are not fed (counted as ``after the last cycle``).
``time``     cycle k gets the input frames logged within half a period of k T, T = 1 ms.
``aligned``  For real-time logs: the sequence rule, except that an input logged less
             than 2 ms before the ECU's voltage frame may have reached the ECU
             only after its task sampled the bus (it was in flight), and so belong
             to a later cycle. The replay searches for the assignment that
             reproduces the logged outputs (see :class:`_Aligner`); a firmware
             change still shows, because no assignment of the logged inputs
             reproduces outputs the changed firmware no longer computes.

Lockstep logs replay identically with every rule except ``time``. A real-time log
replays exactly only as far as its stamps and the rule place each input in the cycle
the ECU took it in; a stall that put the ECU into FAULT is not reconstructed (nor its
fault recovery after the stall). `emb-hil replay --into ecu --cycle-rule RULE LOG`
reports the mismatching frames of a log under each rule.

Within a cycle the frames go to the task in identifier order (as the ECU node does;
the COM layer buckets them per identifier, keeping their order within one).

The log must start at power-on of the run (cycle 0): a fresh ECU starts in INIT with
its E2E counters at 0.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Sequence
from pathlib import Path

from firmware_model.com_contract import ECU_STATUS, ECU_VOLTAGE_CMD, load_contract
from firmware_model.ecu import ECU_INPUTS, ECU_OUTPUTS, EcuTask, RawController
from firmware_model.ecu_config import EcuConfig
from firmware_model.ecu_impl import make_ecu_task
from firmware_model.errors import InputError
from firmware_model.frames import CanFrame
from firmware_model.controllers import make_ecu_controller
from hil.logs.reader import CanLog, LoggedFrame
from hil.replay.cycles import (
    CYCLE_RULES,
    PERIOD_S,
    CycleSplit,
    classify,
    logged_streams,
    split_cycles,
)
from hil.replay.report import ReplayReport, StreamFrame, compare_streams, signal_series

#: importable from here as before the cycle helpers moved to hil.replay.cycles
__all__ = ["ALIGN_BACKTRACK", "ALIGN_BUDGET", "ALIGN_WINDOW_S", "CYCLE_RULES", "PERIOD_S",
           "CycleSplit", "classify", "logged_streams", "replay_into_ecu", "split_cycles"]

#: aligned rule: inputs logged less than this before a voltage frame may be late, s
ALIGN_WINDOW_S = 2 * PERIOD_S
#: aligned rule: how many previous cycles a failed cycle may revise, and how many
#: revisions one failure may try before the cycle is reported as a mismatch
ALIGN_BACKTRACK = 4
ALIGN_BUDGET = 64


def _rx(frames: Sequence[LoggedFrame]) -> list[CanFrame]:
    """Frames for one EcuTask.step, in identifier order (as the ECU node does)."""
    return [CanFrame(f.arbitration_id, f.data) for f in sorted(frames, key=lambda f: f.arbitration_id)]


class _Aligner:
    """The ``aligned`` rule: find when the real-time ECU sampled its inputs.

    In real time the ECU task samples the bus at its tick; a frame logged shortly
    before the ECU's voltage frame may have reached the ECU only after that tick.
    So for cycle k, the inputs logged less than :data:`ALIGN_WINDOW_S` before the
    logged voltage frame of cycle k may belong to cycle k+1 (and may be deferred
    again). A cycle's *candidates* are "consume all" (the sequence rule) down to
    "defer all of those". The search is greedy (most consumed first, the first
    candidate whose outputs equal the logged outputs of the cycle) with bounded
    backtracking: when no candidate of cycle k matches, the choices of the up to
    :data:`ALIGN_BACKTRACK` previous cycles are revised (deferring more) and the
    cycles re-run. When that fails too, cycle k keeps the sequence assignment and
    its mismatch is reported. A firmware change still shows: no assignment of the
    logged frames reproduces outputs the firmware no longer computes.
    """

    def __init__(
        self,
        frames: Sequence[LoggedFrame],
        split: CycleSplit,
        mark_id: int,
        input_ids: set[int],
    ) -> None:
        self.split = split
        self.mark_time = [f.time_s for f in frames if f.arbitration_id == mark_id]
        self.want: dict[int, list[tuple[int, bytes]]] = {}
        for f in frames:
            if f.arbitration_id not in input_ids:
                self.want.setdefault(split.cycle_of[f.index], []).append((f.arbitration_id, f.data))
        self.deferrals = 0
        self.trials = 0

    @staticmethod
    def _clone(task: EcuTask) -> EcuTask:
        memo: dict[int, object] = {id(task.contract): task.contract,
                                   id(task.controller): task.controller,
                                   id(task.config): task.config}
        memo.update({id(layout): layout for layout in task.contract.frames})
        return copy.deepcopy(task, memo)

    def _candidates(self, k: int, queue: list[LoggedFrame]) -> list[int]:
        n_min = len(queue)
        while n_min > 0 and self.mark_time[k] - queue[n_min - 1].time_s < ALIGN_WINDOW_S:
            n_min -= 1
        return list(range(len(queue), n_min - 1, -1))

    def _matches(self, k: int, out: list[CanFrame]) -> bool:
        got = [(f.arbitration_id, f.data) for f in out]
        want = self.want.get(k, [])
        if k == len(self.mark_time) - 1:  # the log may end before the last status
            return got[: len(want)] == want
        return got == want

    def _try(
        self, task: EcuTask, k: int, carry: list[LoggedFrame], first: int
    ) -> tuple[int, EcuTask, list[CanFrame], list[LoggedFrame]] | None:
        """From candidate index ``first`` on, the first matching one (task cloned)."""
        queue = carry + self.split.inputs[k]
        cands = self._candidates(k, queue)
        for ci in range(first, len(cands)):
            self.trials += 1
            trial = self._clone(task)
            out = trial.step(_rx(queue[: cands[ci]]))
            if self._matches(k, out):
                return ci, trial, out, queue[cands[ci]:]
        return None

    def run(self, task: EcuTask) -> tuple[list[list[CanFrame]], list[int], int]:
        """All cycles: outputs per cycle, frames fed per cycle, frames left over."""
        n = len(self.split.inputs)
        before: list[tuple[EcuTask, list[LoggedFrame]]] = []  # state entering cycle k
        choice: list[int] = []  # candidate index taken in cycle k
        n_cands: list[int] = []
        outs: list[list[CanFrame]] = []
        fed: list[int] = []
        forced: dict[int, int] = {}  # cycle -> first candidate index to try
        floor = 0  # cycles before this are final (a reported mismatch, or too far back)
        frontier, budget = 0, ALIGN_BUDGET
        carry: list[LoggedFrame] = []
        k = 0
        while k < n:
            if k > frontier:
                frontier, budget = k, ALIGN_BUDGET  # a new cycle reached: fresh budget
            del before[k:], choice[k:], n_cands[k:], outs[k:], fed[k:]
            before.append((task, carry))
            queue = carry + self.split.inputs[k]
            n_cands.append(len(self._candidates(k, queue)))
            hit = self._try(task, k, carry, forced.get(k, 0))
            if hit is None and budget > 0:
                j = next((j for j in range(k - 1, max(floor, k - ALIGN_BACKTRACK) - 1, -1)
                          if choice[j] + 1 < n_cands[j]), None)
                if j is not None:  # revise cycle j: defer one more frame there
                    budget -= 1
                    forced[j] = choice[j] + 1
                    for m in range(j + 1, n):
                        forced.pop(m, None)
                    task, carry = before[j]
                    k = j
                    continue
            if hit is None:  # no assignment reproduces cycle k: report it as it is
                task = self._clone(task)
                out, rest, ci = task.step(_rx(queue)), [], 0
                floor = k + 1
            else:
                ci, task, out, rest = hit
            choice.append(ci)
            outs.append(out)
            fed.append(len(queue) - len(rest))
            carry = rest
            k += 1
        self.deferrals = sum(len(c) for _t, c in before)
        return outs, fed, len(carry)


def replay_into_ecu(
    log: CanLog,
    *,
    controller: RawController | None = None,
    tables_path: str | Path | None = None,
    config: EcuConfig | None = None,
    dbc_path: str | Path | None = None,
    cycle_rule: str = "sequence",
    progress: Callable[[int, int], None] | None = None,
    impl: str = "python",
) -> ReplayReport:
    """Feed ``log``'s ECU inputs into a fresh ECU and compare its outputs.

    ``impl``: the ECU implementation (:mod:`firmware_model.ecu_impl`: ``python``, the
    integer model, or ``c``, the C firmware); the report names it.

    ``controller``: any raw controller (:class:`firmware_model.ecu.RawController`);
    default the ECU's default controller
    (:data:`firmware_model.controllers.DEFAULT_CONTROLLER`) on the fuzzy table of
    ``tables_path`` (the shipped table if None).
    ``progress(cycle, cycles)`` is called after every cycle (sequence and time
    rules). Returns the comparison.
    """
    contract = load_contract(dbc_path)
    contract.require()
    if controller is None:
        controller = make_ecu_controller(tables_path=tables_path)
    frames, skipped = classify(log, contract, ECU_INPUTS, ECU_OUTPUTS)
    voltage = contract.frame(ECU_VOLTAGE_CMD)
    out_layouts = [contract.frame(n) for n in ECU_OUTPUTS]
    input_ids = {contract.frame(n).frame_id for n in ECU_INPUTS}
    aligned = cycle_rule == "aligned"
    split = split_cycles(frames, mark_id=voltage.frame_id, input_ids=input_ids,
                         rule="sequence" if aligned else cycle_rule)
    if not split.inputs:
        raise InputError(
            f"{log.path}: no {ECU_VOLTAGE_CMD} frame (0x{voltage.frame_id:03X}) in the log: "
            "nothing to compare the ECU against"
        )
    skipped["after the last cycle"] = split.not_fed

    expected = logged_streams(frames, out_layouts, split)
    task = make_ecu_task(impl, controller, config, contract)
    actual: dict[int, list[StreamFrame]] = {layout.frame_id: [] for layout in out_layouts}
    fed = 0
    if aligned:
        aligner = _Aligner(frames, split, voltage.frame_id, input_ids)
        outs, fed_per_cycle, left = aligner.run(task)
        fed = sum(fed_per_cycle)
    else:
        outs, left = [], 0
        for k, inputs in enumerate(split.inputs):
            outs.append(task.step(_rx(inputs)))
            fed += len(inputs)
            if progress is not None:
                progress(k + 1, len(split.inputs))
    for k, out in enumerate(outs):
        for frame in out:
            actual.setdefault(frame.arbitration_id, []).append(StreamFrame(frame.data, None, k))
    skipped["after the last cycle"] += left

    report = ReplayReport(mode="ecu", log=log.summary(), cycle_rule=cycle_rule,
                          cycles=len(split.inputs), frames_fed=fed, skipped=skipped,
                          tolerances={"all signals": "exact (byte-identical payload)"})
    report.extra["ecu_impl"] = impl
    if aligned:
        report.extra["aligned"] = {"window_s": ALIGN_WINDOW_S,
                                   "frame_deferrals": aligner.deferrals,
                                   "trials": aligner.trials}
    last_cycle = len(split.inputs) - 1
    for layout in out_layouts:
        stats, mismatches = compare_streams(
            layout, contract, expected[layout.frame_id], actual[layout.frame_id],
            log_ended_at_cycle=last_cycle,
        )
        report.add(layout.name, stats, mismatches)
    status = contract.frame(ECU_STATUS)
    report.series = [
        signal_series(voltage, contract, expected[voltage.frame_id], actual[voltage.frame_id],
                      "VoltageCmd_MotorVoltage"),
        *(signal_series(status, contract, expected[status.frame_id], actual[status.frame_id], sig)
          for sig in ("Status_ClampForce", "Status_EcuState")),
    ]
    return report
