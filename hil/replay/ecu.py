"""Re-simulating the ECU from a log: logged inputs in, outputs compared frame by frame.

:func:`replay_into_ecu` feeds the logged VCU_BrakeRequest, CORNER_ClampForce and
CORNER_MotorState frames into a fresh :class:`firmware_model.ecu.EcuTask` (default:
the shipped fixed-point controller) cycle by cycle and compares the ECU_VoltageCmd
and ECU_Status frames it sends with the logged ones, byte for byte
(:mod:`hil.replay.report`).

Which logged frames belong to task cycle k is a *cycle rule* (:data:`CYCLE_RULES`):

``sequence`` (default) The ECU sends exactly one ECU_VoltageCmd per cycle, so the
             logged voltage frames are the cycle marks: cycle k's inputs are the
             input frames logged after the voltage frame of cycle k-1 and before
             that of cycle k (for cycle 0: before the first one). This is the rule
             the lockstep ECU node itself applies ("every frame that arrives after
             the ECU sent ECU_VoltageCmd of cycle k-1 belongs to cycle k"). It uses
             no timestamp, so it holds for lockstep logs (faster than real time,
             irregular spacing) and under any jitter. Input frames after the last
             voltage frame belong to a cycle whose output the log does not hold:
             they are not fed (counted as ``after the last cycle``).
``time``     Cycle k gets the input frames logged in [(k - 1/2) T, (k + 1/2) T)
             after the log's first frame, T = 1 ms (round to the nearest cycle). Use
             it for logs of real-time runs whose voltage frames were not all
             logged; it is only as good as the timestamps (jitter > T/2 moves a
             frame to a neighbouring cycle).
``aligned``  For real-time logs: the sequence rule, except that an input logged less
             than 2 ms before the ECU's voltage frame may have reached the ECU
             only after its task sampled the bus (it was in flight), and so belong
             to a later cycle. The replay searches for the assignment that
             reproduces the logged outputs (see :class:`_Aligner`); a firmware
             change still shows, because no assignment of the logged inputs
             reproduces outputs the changed firmware no longer computes.

Measured (``emb-hil run --mode realtime``, then ``emb-hil replay --into ecu``):
three ``step`` logs gave 1, 8 and 15 mismatching frames of 550 with ``sequence``,
63 to 76 with ``time`` and 0 with ``aligned``; a ``paper-fig7`` log during which the
machine stalled the bus for 3 ms (the ECU went to FAULT) gave 82, 188 and 21 of 660
(the ECU's 20-frame fault recovery after the stall is not reconstructed). Those logs
carried the recorder's receive stamps; since emb-mesh stamps each frame with its send
time (14 Dec, 05:00 UTC), three new ``step`` logs gave 3, 2 and 2 with ``sequence``,
the same with ``time`` and 0 with ``aligned``. Lockstep logs replay identically with
every rule except ``time``.

Within a cycle the frames go to the task in identifier order (as the ECU node does;
the COM layer buckets them per identifier, keeping their order within one).

The log must start at power-on of the run (cycle 0): a fresh ECU starts in INIT with
its E2E counters at 0.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from firmware_model.com_contract import ECU_STATUS, ECU_VOLTAGE_CMD, Contract, load_contract
from firmware_model.ecu import ECU_INPUTS, ECU_OUTPUTS, EcuTask, RawController
from firmware_model.ecu_config import EcuConfig
from firmware_model.errors import InputError
from firmware_model.frames import CanFrame, FrameLayout
from firmware_model.fuzzy_fixed import FixedFuzzyController
from hil.logs.reader import CanLog, LoggedFrame
from hil.replay.report import ReplayReport, StreamFrame, compare_streams, signal_series

PERIOD_S = 1e-3  # the ECU task period T (architecture.md)
#: aligned rule: inputs logged less than this before a voltage frame may be late, s
ALIGN_WINDOW_S = 2 * PERIOD_S
#: aligned rule: how many previous cycles a failed cycle may revise, and how many
#: revisions one failure may try before the cycle is reported as a mismatch
ALIGN_BACKTRACK = 4
ALIGN_BUDGET = 64


@dataclass
class CycleSplit:
    """Logged frames assigned to cycles: ``inputs[k]`` are fed in cycle k."""

    inputs: list[list[LoggedFrame]]
    cycle_of: dict[int, int] = field(default_factory=dict)  # frame index -> cycle
    not_fed: int = 0  # input frames outside every cycle (after the last one)


def _split_by_sequence(
    frames: Sequence[LoggedFrame],
    mark_id: int,
    input_ids: frozenset[int],
    _period_s: float,
    output_lag: int,
) -> CycleSplit:
    split = CycleSplit(inputs=[])
    pending: list[LoggedFrame] = []
    for frame in frames:
        k = len(split.inputs)
        if frame.arbitration_id == mark_id:
            if mark_id in input_ids:
                pending.append(frame)
            split.inputs.append(pending)
            pending = []
            split.cycle_of[frame.index] = k
        elif frame.arbitration_id in input_ids:
            pending.append(frame)
            split.cycle_of[frame.index] = k
        else:  # an output of the node, sent after mark k-1 (see split_cycles)
            split.cycle_of[frame.index] = max(0, k - 1 + output_lag)
    split.not_fed = len(pending)
    return split


def _split_by_time(
    frames: Sequence[LoggedFrame],
    mark_id: int,
    input_ids: frozenset[int],
    period_s: float,
    _output_lag: int,
) -> CycleSplit:
    def cycle(frame: LoggedFrame) -> int:
        return int(frame.time_s / period_s + 0.5)  # time_s >= 0: round half up

    marks = [f for f in frames if f.arbitration_id == mark_id]
    if not marks:
        return CycleSplit(inputs=[], not_fed=sum(f.arbitration_id in input_ids for f in frames))
    n_cycles = cycle(marks[-1]) + 1
    split = CycleSplit(inputs=[[] for _ in range(n_cycles)])
    for frame in frames:
        k = cycle(frame)
        split.cycle_of[frame.index] = k
        if frame.arbitration_id in input_ids:
            if k < n_cycles:
                split.inputs[k].append(frame)
            else:
                split.not_fed += 1
    return split


#: cycle rule name -> split function (see the module docstring; ``aligned`` is the
#: sequence split plus the search of :class:`_Aligner`, in :func:`replay_into_ecu`)
CYCLE_RULES: dict[str, Callable[..., CycleSplit]] = {
    "sequence": _split_by_sequence,
    "time": _split_by_time,
}


def split_cycles(
    frames: Sequence[LoggedFrame],
    *,
    mark_id: int,
    input_ids: Iterable[int],
    rule: str = "sequence",
    period_s: float = PERIOD_S,
    output_lag: int = 0,
) -> CycleSplit:
    """Assign ``frames`` (of the node's inputs and outputs) to cycles by ``rule``.

    ``mark_id``: the frame sent once per cycle that closes the cycle (it is an input
    when it is in ``input_ids``). ``output_lag`` (sequence rule): an output frame
    logged after mark k-1 belongs to cycle k-1+output_lag: 0 for the ECU (its status
    follows its own voltage frame), 1 for the corner (its sensor frames of cycle k
    answer the voltage frame of cycle k-1).
    """
    try:
        split = CYCLE_RULES[rule]
    except KeyError:
        raise InputError(f"cycle rule {rule!r}: unknown (known: {', '.join(CYCLE_RULES)})") from None
    return split(frames, mark_id, frozenset(input_ids), period_s, output_lag)


def classify(
    log: CanLog, contract: Contract, inputs: Sequence[str], outputs: Sequence[str]
) -> tuple[list[LoggedFrame], dict[str, int]]:
    """The frames of ``log`` that are inputs or outputs of the node, plus skip counts.

    Skipped (and counted): error and remote frames, frames outside the DBC
    (unknown identifier, extended identifier), and DBC frames the node neither
    receives nor sends.
    """
    by_id = contract.by_id()
    wanted = {contract.frame(n).frame_id for n in (*inputs, *outputs)}
    skipped = {"error or remote frames": 0, "outside the DBC": 0, "not for this node": 0}
    kept: list[LoggedFrame] = []
    for frame in log.frames:
        if not frame.is_data_frame:
            skipped["error or remote frames"] += 1
        elif frame.is_extended_id or frame.is_fd or frame.arbitration_id not in by_id:
            skipped["outside the DBC"] += 1
        elif frame.arbitration_id not in wanted:
            skipped["not for this node"] += 1
        else:
            kept.append(frame)
    return kept, skipped


def logged_streams(
    frames: Sequence[LoggedFrame], layouts: Sequence[FrameLayout], split: CycleSplit
) -> dict[int, list[StreamFrame]]:
    """Per output identifier, the logged frames in order, with time and cycle."""
    ids = {layout.frame_id for layout in layouts}
    streams: dict[int, list[StreamFrame]] = {i: [] for i in ids}
    for frame in frames:
        if frame.arbitration_id in ids:
            streams[frame.arbitration_id].append(
                StreamFrame(frame.data, frame.time_s, split.cycle_of.get(frame.index))
            )
    return streams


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
) -> ReplayReport:
    """Feed ``log``'s ECU inputs into a fresh ECU and compare its outputs.

    ``controller``: any raw controller (``step(int) -> int``); default the
    fixed-point controller of ``tables_path`` (the shipped table if None).
    ``progress(cycle, cycles)`` is called after every cycle (sequence and time
    rules). Returns the comparison.
    """
    contract = load_contract(dbc_path)
    contract.require()
    if controller is None:
        controller = FixedFuzzyController.load(tables_path)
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
    task = EcuTask(controller, config, contract)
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
