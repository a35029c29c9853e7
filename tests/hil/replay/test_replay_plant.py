"""Replay into the plant: logged voltages drive a fresh corner; sensor frames compared."""

from __future__ import annotations

import dataclasses
from collections import Counter
from pathlib import Path

import pytest

from firmware_model.errors import InputError
from hil.logs.reader import read_log
from hil.replay.reference_logs import reference_logs
from hil.replay.plant import DEFAULT_TOLERANCES_RAW, parse_tolerances, replay_into_plant
from plant.params import load_params

REFERENCE = [(e, p) for e, p in reference_logs() if e["mode"] == "lockstep"]
IDS = [entry["file"] for entry, _ in REFERENCE]
FIG7 = next(path for entry, path in REFERENCE if entry["file"] == "paper-fig7.asc")


@pytest.mark.parametrize(("entry", "path"), REFERENCE, ids=IDS)
def test_reference_log_replays_into_the_plant_within_tolerance(entry: dict, path: Path) -> None:
    log = read_log(path)
    report = replay_into_plant(log)
    counts = Counter(f.arbitration_id for f in log.frames)
    assert report.frames_compared == counts[0x0B0] + counts[0x0C0]
    assert report.mismatches == 0, report.format_text()
    # every compared signal within its documented tolerance (counters: exact)
    for stats in report.per_frame.values():
        assert stats.max_abs_diff
        for name, diff in stats.max_abs_diff.items():
            assert diff <= DEFAULT_TOLERANCES_RAW.get(name, 0), (name, diff)


def test_a_changed_plant_parameter_is_caught_beyond_the_tolerance() -> None:
    params = load_params()
    stiffer = dataclasses.replace(params, pad_n_per_m=params.pad_n_per_m * 1.05)
    report = replay_into_plant(read_log(FIG7), params=stiffer)
    assert report.exit_code == 1
    first = report.first_mismatches(1)[0]
    assert first.frame in ("CORNER_ClampForce", "CORNER_MotorState")
    assert any(name.endswith(("Measured", "Speed", "Current", "SpindlePos"))
               for name in first.differing)


def test_tolerance_decides_what_counts_as_a_mismatch() -> None:
    params = load_params()
    stiffer = dataclasses.replace(params, pad_n_per_m=params.pad_n_per_m * 1.05)
    log = read_log(FIG7)
    strict = replay_into_plant(log, params=stiffer)
    worst = {sig: d for s in strict.per_frame.values() for sig, d in s.max_abs_diff.items()}
    loose = {name: worst.get(name, 0) for name in DEFAULT_TOLERANCES_RAW}
    relaxed = replay_into_plant(log, params=stiffer, tolerances_raw=loose)
    # within the measured worst differences nothing mismatches except exact signals
    assert relaxed.mismatches < strict.mismatches
    assert all(not set(m.differing) & set(DEFAULT_TOLERANCES_RAW)
               for m in relaxed.mismatch_list)


def test_parse_tolerances_accepts_signals_and_rejects_junk() -> None:
    assert parse_tolerances(["ClampForce_Measured=5"])["ClampForce_Measured"] == 5
    assert parse_tolerances([])["MotorState_Speed"] == DEFAULT_TOLERANCES_RAW["MotorState_Speed"]
    for bad in ("Nope=1", "ClampForce_Measured", "ClampForce_Measured=x",
                "ClampForce_Measured=-1"):
        with pytest.raises(InputError, match="--tolerance"):
            parse_tolerances([bad])
