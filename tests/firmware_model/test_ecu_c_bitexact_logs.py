"""Every reference log of can/logs, replayed into the Python ECU and the C ECU: the same
frames out and the same state in every cycle, and the C ECU alone reproduces the logged
ECU outputs. The cycles are split as the harness's replay (hil/replay/ecu.py) splits
them, with the log's cycle rule from the manifest; the ``aligned`` rule's search clones
the task it runs, so CEcuTask's deepcopy is used there."""

from __future__ import annotations

import pytest

from firmware_model.ecu_c import c_ecu_unavailable

pytestmark = pytest.mark.skipif(c_ecu_unavailable() is not None, reason=str(c_ecu_unavailable()))

from firmware_model.com_contract import ECU_VOLTAGE_CMD, load_contract  # noqa: E402
from firmware_model.ecu import ECU_INPUTS, ECU_OUTPUTS, EcuTask  # noqa: E402
from firmware_model.ecu_c import CEcuTask  # noqa: E402
from firmware_model.ecu_c_check import state_differences  # noqa: E402
from firmware_model.controllers import make_ecu_controller  # noqa: E402
from hil.logs.reader import LoggedFrame, read_log  # noqa: E402
from hil.replay import ecu as replay_ecu  # noqa: E402
from hil.replay.cycles import classify, split_cycles  # noqa: E402
from hil.replay.reference_logs import reference_logs  # noqa: E402

REFERENCE = reference_logs()  # (manifest entry, path) per log
IDS = [entry["file"] for entry, _ in REFERENCE]


def _per_cycle_inputs(path, rule: str, controller: str) -> list[list[LoggedFrame]]:
    """The input frames of each task cycle as the Python replay settles them (for the
    aligned rule: the assignment its search found for the Python task)."""
    contract = load_contract()
    frames, _skipped = classify(read_log(path), contract, ECU_INPUTS, ECU_OUTPUTS)
    mark = contract.frame(ECU_VOLTAGE_CMD).frame_id
    input_ids = {contract.frame(n).frame_id for n in ECU_INPUTS}
    split = split_cycles(frames, mark_id=mark, input_ids=input_ids,
                         rule="sequence" if rule == "aligned" else rule)
    if rule != "aligned":
        return [list(inputs) for inputs in split.inputs]
    aligner = replay_ecu._Aligner(frames, split, mark, input_ids)
    _outs, fed, _left = aligner.run(EcuTask(make_ecu_controller(controller)))
    cycles, carry = [], []
    for k, inputs in enumerate(split.inputs):
        queue = carry + list(inputs)
        cycles.append(queue[:fed[k]])
        carry = queue[fed[k]:]
    return cycles


@pytest.mark.parametrize(("entry", "path"), REFERENCE, ids=IDS)
def test_python_and_c_send_the_same_frames_every_cycle(entry: dict, path) -> None:
    cycles = _per_cycle_inputs(path, entry["ecu_cycle_rule"], entry["controller"])
    assert len(cycles) == entry["cycles"]
    # the log's controller (the manifest's); each task its own controller object
    py = EcuTask(make_ecu_controller(entry["controller"]))
    c = CEcuTask(make_ecu_controller(entry["controller"]))
    sent = 0
    for k, inputs in enumerate(cycles):
        rx = replay_ecu._rx(inputs)
        out_py, out_c = py.step(rx), c.step(rx)
        assert out_py == out_c, f"cycle {k}: python {out_py}, c {out_c}"
        diffs = state_differences(py, c)
        assert not diffs, f"cycle {k}: {diffs}"
        sent += len(out_c)
    assert sent == entry["replay_ecu"]["frames_compared"] or entry["mode"] == "realtime"


@pytest.mark.parametrize(("entry", "path"), REFERENCE, ids=IDS)
def test_the_c_ecu_reproduces_the_logged_outputs(entry: dict, path) -> None:
    """The C task alone, fed by the replay's cycle split (the aligned rule's search
    runs on the C task itself, cloning it), sends exactly the logged ECU frames."""
    contract = load_contract()
    frames, _skipped = classify(read_log(path), contract, ECU_INPUTS, ECU_OUTPUTS)
    mark = contract.frame(ECU_VOLTAGE_CMD).frame_id
    input_ids = {contract.frame(n).frame_id for n in ECU_INPUTS}
    rule = entry["ecu_cycle_rule"]
    split = split_cycles(frames, mark_id=mark, input_ids=input_ids,
                         rule="sequence" if rule == "aligned" else rule)
    task = CEcuTask(make_ecu_controller(entry["controller"]))
    if rule == "aligned":
        outs, _fed, _left = replay_ecu._Aligner(frames, split, mark, input_ids).run(task)
    else:
        outs = [task.step(replay_ecu._rx(inputs)) for inputs in split.inputs]
    logged: dict[int, list[tuple[int, bytes]]] = {}
    for f in frames:
        if f.arbitration_id not in input_ids:
            logged.setdefault(split.cycle_of[f.index], []).append((f.arbitration_id, bytes(f.data)))
    compared = 0
    for k, out in enumerate(outs):
        got = [(f.arbitration_id, f.data) for f in out]
        want = logged.get(k, [])
        if k == len(outs) - 1:  # the log may end before the last status frame
            got = got[:len(want)]
        assert got == want, f"cycle {k}: C sent {got}, the log has {want}"
        compared += len(want)
    assert compared == entry["replay_ecu"]["frames_compared"]
