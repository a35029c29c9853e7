"""A node's logged frames, assigned to its task cycles: shared by the ECU and corner replays.

:func:`classify` keeps the frames of a log that are a node's inputs or outputs (and
counts the others), :func:`split_cycles` assigns them to the node's task cycles by a
*cycle rule* (:data:`CYCLE_RULES`), :func:`logged_streams` gives the logged output
frames per identifier with their time and cycle, for the comparison
(:mod:`hil.replay.report`).

``sequence`` (default) The node sends exactly one *mark* frame per cycle (the ECU its
             ECU_VoltageCmd, the corner its CORNER_ClampForce), so the logged marks
             are the cycle boundaries: cycle k's inputs are the input frames logged
             after the mark of cycle k-1 and before that of cycle k (for cycle 0:
             before the first one). It uses no timestamp, so it holds for lockstep
             logs (faster than real time, irregular spacing) and under any jitter.
             Input frames after the last mark belong to a cycle whose output the log
             does not hold: they are not fed (``not_fed``).
``time``     Cycle k gets the input frames logged in [(k - 1/2) T, (k + 1/2) T)
             after the log's first frame, T = :data:`PERIOD_S` (round to the nearest
             cycle). For logs of real-time runs whose marks were not all logged; it is
             only as good as the timestamps (jitter > T/2 moves a frame to a
             neighbouring cycle).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field

from firmware_model.com_contract import Contract
from firmware_model.errors import InputError
from firmware_model.frames import FrameLayout
from hil.logs.reader import CanLog, LoggedFrame
from hil.replay.report import StreamFrame

PERIOD_S = 1e-3  # the ECU task period T, s (architecture.md)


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


#: cycle rule name -> split function (see the module docstring; the ECU replay's
#: ``aligned`` rule is the sequence split plus a search, :mod:`hil.replay.ecu`)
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
