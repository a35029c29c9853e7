"""Replay into the ECU: the reference logs are a regression suite for the firmware."""

from __future__ import annotations

import dataclasses
import random
from collections import Counter
from pathlib import Path

import can
import pytest

from firmware_model.controllers import DEFAULT_CONTROLLER
from firmware_model.fuzzy_fixed import FixedFuzzyController
from firmware_model.fuzzy_rate import FixedFuzzyRateController
from hil.logs.reader import LOG_FORMATS, read_log
from hil.replay.reference_logs import frame_digest, reference_logs
from hil.replay.cycles import split_cycles
from hil.replay.ecu import replay_into_ecu

REFERENCE = reference_logs()
IDS = [entry["file"] for entry, _ in REFERENCE]
FIG7 = next(path for entry, path in REFERENCE if entry["file"] == "paper-fig7.asc")
REALTIME = next(path for entry, path in REFERENCE if entry["mode"] == "realtime")


def _rewrite(path: Path, frames: list[can.Message]) -> Path:
    with can.Logger(str(path)) as logger:
        for msg in frames:
            logger.on_message_received(msg)
    return path


def _messages(log_path: Path) -> list[can.Message]:
    return [
        can.Message(timestamp=f.timestamp_s, arbitration_id=f.arbitration_id,
                    is_extended_id=False, data=f.data)
        for f in read_log(log_path).frames
    ]


@pytest.mark.parametrize(("entry", "path"), REFERENCE, ids=IDS)
def test_reference_log_replays_identically_into_the_ecu(entry: dict, path: Path) -> None:
    log = read_log(path)
    assert frame_digest(log) == entry["frame_digest_sha256"]  # the file is the recorded one
    report = replay_into_ecu(log, cycle_rule=entry["ecu_cycle_rule"])
    counts = Counter(f.arbitration_id for f in log.frames)
    assert report.cycles == counts[0x0A0] == entry["cycles"]
    # every logged voltage and status frame was compared, none differed
    assert report.frames_compared == counts[0x0A0] + counts[0x180]
    assert report.mismatches == 0 and report.exit_code == 0, report.format_text()


def _logs_law(table_law: object) -> FixedFuzzyRateController:
    """The reference logs' controller (the manifest's, the ECU's default) on ``table_law``."""
    assert {entry["controller"] for entry, _ in REFERENCE} == {DEFAULT_CONTROLLER} == {"fuzzy-rate"}
    return FixedFuzzyRateController(table_controller=table_law)  # type: ignore[arg-type]


def _most_used_table_index(log_path: Path) -> int:
    base = FixedFuzzyController.load()
    used: Counter[int] = Counter()

    class Recording:
        def step(self, error_raw: int) -> int:
            used[base.trace(error_raw)["table_index"]] += 1
            return base.step(error_raw)

    rule = "aligned" if log_path == REALTIME else "sequence"
    report = replay_into_ecu(read_log(log_path), controller=_logs_law(Recording()), cycle_rule=rule)
    assert report.mismatches == 0  # the recording law is the logs' law
    return used.most_common(1)[0][0]


def test_one_lsb_change_of_one_table_entry_is_caught() -> None:
    base = FixedFuzzyController.load()
    table = base.table
    index = _most_used_table_index(FIG7)
    one_output_lsb = 1 << table.frac_bits  # entries hold voltage raw * 2^frac_bits
    values = list(table.values)
    values[index] += one_output_lsb
    changed = FixedFuzzyController(dataclasses.replace(table, values=tuple(values)))
    report = replay_into_ecu(read_log(FIG7), controller=_logs_law(changed))
    assert report.exit_code == 1 and report.mismatches > 0
    first = report.first_mismatches(1)[0]
    assert first.frame == "ECU_VoltageCmd" and "VoltageCmd_MotorVoltage" in first.differing
    delta = first.actual["VoltageCmd_MotorVoltage"] - first.expected["VoltageCmd_MotorVoltage"]
    # exactly one voltage LSB (negative for negative errors: the table is odd-folded)
    assert abs(delta) == pytest.approx(0.01)
    assert first.cycle is not None and first.time_s is not None


def test_one_lsb_change_is_caught_in_a_realtime_log_with_the_aligned_rule() -> None:
    table = FixedFuzzyController.load().table
    values = list(table.values)
    values[_most_used_table_index(REALTIME)] += 1 << table.frac_bits
    changed = FixedFuzzyController(dataclasses.replace(table, values=tuple(values)))
    log = read_log(REALTIME)
    assert replay_into_ecu(log, cycle_rule="aligned").mismatches == 0
    report = replay_into_ecu(log, controller=_logs_law(changed), cycle_rule="aligned")
    assert report.mismatches > 0
    assert report.to_dict()["aligned"]["trials"] > 0


def test_the_shipped_table_unchanged_in_memory_still_matches() -> None:
    # the control for the test above: a rebuilt controller with the same values matches
    table = FixedFuzzyController.load().table
    same = FixedFuzzyController(dataclasses.replace(table, values=tuple(table.values)))
    assert replay_into_ecu(read_log(FIG7), controller=_logs_law(same)).mismatches == 0


@pytest.mark.parametrize("suffix", sorted(LOG_FORMATS))
def test_every_python_can_format_of_a_reference_log_replays_identically(
    tmp_path: Path, suffix: str
) -> None:
    path = _rewrite(tmp_path / f"fig7{suffix}", _messages(FIG7))
    report = replay_into_ecu(read_log(path))
    assert report.frames_compared > 600 and report.mismatches == 0


def test_frames_outside_the_dbc_are_skipped_and_counted(tmp_path: Path) -> None:
    msgs = _messages(FIG7)
    mixed: list[can.Message] = []
    for i, msg in enumerate(msgs):
        mixed.append(msg)
        if i % 50 == 0:
            mixed.append(can.Message(timestamp=msg.timestamp, arbitration_id=0x7FF,
                                     is_extended_id=False, data=b"\x01\x02"))
            mixed.append(can.Message(timestamp=msg.timestamp, arbitration_id=0x0A0,
                                     is_extended_id=True, data=b"\x00" * 4))
        if i % 200 == 0:
            mixed.append(can.Message(timestamp=msg.timestamp, is_error_frame=True))
    path = _rewrite(tmp_path / "mixed.blf", mixed)
    report = replay_into_ecu(read_log(path))
    n50, n200 = len(range(0, len(msgs), 50)), len(range(0, len(msgs), 200))
    assert report.skipped["outside the DBC"] == 2 * n50
    assert report.skipped["error or remote frames"] == n200
    assert report.mismatches == 0


def test_a_corrupted_logged_input_changes_what_the_replayed_ecu_reports(tmp_path: Path) -> None:
    # flip one bit of one CORNER_ClampForce payload: the replayed ECU's E2E check fails,
    # so its ECU_Status differs from the one logged (which saw the intact frame)
    msgs = _messages(FIG7)
    forces = [i for i, m in enumerate(msgs) if m.arbitration_id == 0x0B0]
    target = forces[len(forces) // 2]
    data = bytearray(msgs[target].data)
    data[2] ^= 0x01
    msgs[target].data = data
    report = replay_into_ecu(read_log(_rewrite(tmp_path / "flip.asc", msgs)))
    assert report.mismatches >= 1
    status = [m for m in report.mismatch_list if m.frame == "ECU_Status"]
    assert status and "Status_FltForceE2E" in status[0].differing
    assert status[0].expected["Status_FltForceE2E"] == "OK"
    assert status[0].actual["Status_FltForceE2E"] == "FAULT"


def test_sequence_rule_ignores_timestamps_entirely(tmp_path: Path) -> None:
    rng = random.Random(7)
    msgs = _messages(FIG7)
    t = 0.0
    for msg in msgs:  # arbitrary, monotonic, very irregular spacing
        t += rng.choice((0.0, 1e-6, 3e-3, 0.05))
        msg.timestamp = t
    report = replay_into_ecu(read_log(_rewrite(tmp_path / "warped.log", msgs)))
    assert report.mismatches == 0 and report.cycles == 600


def test_time_rule_assigns_cycles_from_timestamps_with_jitter(tmp_path: Path) -> None:
    # a log with real-time stamps: every frame at its cycle's time k*T plus up to
    # +-0.4 ms jitter (inputs of cycle k before its voltage frame, order kept)
    log = read_log(FIG7)
    split = split_cycles(log.frames, mark_id=0x0A0, input_ids={0x0B0, 0x0C0, 0x100})
    rng = random.Random(3)
    msgs, last = [], 0.0
    for f in log.frames:
        k = split.cycle_of[f.index]
        stamp = max(last, k * 1e-3 + rng.uniform(-4e-4, 4e-4))
        last = stamp
        msgs.append(can.Message(timestamp=stamp, arbitration_id=f.arbitration_id,
                                is_extended_id=False, data=f.data))
    path = _rewrite(tmp_path / "realtime.csv", msgs)
    assert replay_into_ecu(read_log(path), cycle_rule="time").mismatches == 0
    # the same log with the step's request frame stamped one cycle late is caught
    reqs = [i for i, m in enumerate(msgs) if m.arbitration_id == 0x100]
    step = next(b for a, b in zip(reqs, reqs[1:]) if msgs[a].data[2:] != msgs[b].data[2:])
    msgs[step].timestamp += 1e-3
    msgs.sort(key=lambda m: m.timestamp)
    moved = replay_into_ecu(read_log(_rewrite(tmp_path / "late.csv", msgs)), cycle_rule="time")
    assert moved.mismatches > 0
