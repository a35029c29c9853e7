"""`emb-hil replay` through the real CLI: exit codes 0 / 1 / 2, JSON, one-line errors."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

from collections import Counter

import pytest

from firmware_model.fuzzy_fixed import FixedFuzzyController
from firmware_model.fuzzy_rate import FixedFuzzyRateController
from firmware_model.fuzzy_tables import table_to_json
from hil.cli import main
from hil.logs.reader import read_log
from hil.replay.reference_logs import reference_logs
from hil.replay.ecu import replay_into_ecu

REPO = Path(__file__).resolve().parents[3]
FIG7 = next(path for entry, path in reference_logs() if entry["file"] == "paper-fig7.asc")
STEP = next(path for entry, path in reference_logs() if entry["file"] == "step.blf")


def _cli(*argv: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "hil.cli", "replay", *argv], cwd=REPO,
                          capture_output=True, text=True, timeout=120)


def test_identical_replay_into_ecu_exits_0_and_writes_json(tmp_path: Path) -> None:
    out = tmp_path / "ecu.json"
    done = _cli(str(FIG7), "--into", "ecu", "--json", str(out), "--plot", str(tmp_path / "e.png"))
    assert done.returncode == 0, done.stderr
    assert "mismatches: 0 -> IDENTICAL" in done.stdout
    doc = json.loads(out.read_text())
    assert doc["identical"] is True and doc["frames_compared"] == 660 and doc["cycles"] == 600
    assert doc["per_frame"]["ECU_VoltageCmd"]["compared"] == 600
    assert (tmp_path / "e.png").stat().st_size > 10_000


def _most_used_entry(log_path: Path) -> int:
    base = FixedFuzzyController.load()
    used: Counter[int] = Counter()

    class Recording:
        def step(self, error_raw: int) -> int:
            used[base.trace(error_raw)["table_index"]] += 1
            return base.step(error_raw)

    law = FixedFuzzyRateController(table_controller=Recording())  # type: ignore[arg-type]
    assert replay_into_ecu(read_log(log_path), controller=law).mismatches == 0  # the logs' law
    return used.most_common(1)[0][0]


def test_changed_firmware_table_exits_1_with_first_mismatches(tmp_path: Path) -> None:
    base = FixedFuzzyController.load().table
    values = list(base.values)
    values[_most_used_entry(STEP)] += 1 << base.frac_bits  # + one voltage LSB (0.01 V)
    changed = dataclasses.replace(base, values=tuple(values))
    tables = tmp_path / "changed_table.json"
    tables.write_text(table_to_json(changed, {}, "test"))
    out = tmp_path / "ecu.json"
    done = _cli(str(STEP), "--into", "ecu", "--tables", str(tables), "--json", str(out))
    assert done.returncode == 1, done.stderr
    assert "DIFFERENT" in done.stdout and "VoltageCmd_MotorVoltage expected" in done.stdout
    doc = json.loads(out.read_text())
    assert doc["identical"] is False and doc["mismatches"] > 0
    first = doc["first_mismatches"][0]
    assert first["id"] == "0x0A0" and first["frame"] == "ECU_VoltageCmd"
    assert first["time_s"] is not None and first["cycle"] is not None
    assert set(first["expected"]) >= {"VoltageCmd_MotorVoltage", "VoltageCmd_Counter", "_data"}
    assert first["expected"]["VoltageCmd_MotorVoltage"] != first["actual"]["VoltageCmd_MotorVoltage"]


def test_a_log_of_another_controller_replays_identically_with_its_controller(tmp_path: Path) -> None:
    # recorded with the paper's law: different from the ECU's default, the same with --controller
    log = tmp_path / "fuzzy.asc"
    run = subprocess.run([sys.executable, "-m", "hil.cli", "run", "--scenario", "paper-fig7",
                          "--duration", "0.3", "--controller", "fuzzy", "--quiet", "--log", str(log)],
                         cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    assert _cli(str(log), "--into", "ecu").returncode == 1
    done = _cli(str(log), "--into", "ecu", "--controller", "fuzzy")
    assert done.returncode == 0 and "IDENTICAL" in done.stdout, done.stdout + done.stderr
    wrong = _cli(str(log), "--into", "plant", "--controller", "fuzzy")
    assert wrong.returncode == 2
    assert wrong.stderr.strip() == "emb-hil: error: --controller fuzzy: applies to --into ecu only"


def test_replay_into_plant_exits_0(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    code = main(["replay", str(STEP), "--into", "plant", "--json", str(tmp_path / "p.json")])
    assert code == 0, capsys.readouterr().err
    doc = json.loads((tmp_path / "p.json").read_text())
    assert doc["mode"] == "plant" and doc["identical"] and doc["frames_compared"] == 550
    assert doc["tolerances"]["raw_lsb"]["ClampForce_Measured"] == 1


def _truncated_asc(tmp: Path) -> Path:
    lines = FIG7.read_bytes().splitlines(keepends=True)
    path = tmp / "cut.asc"
    path.write_bytes(b"".join(lines[:300]) + lines[300][:25])
    return path


def _corrupt_blf(tmp: Path) -> Path:
    raw = bytearray(STEP.read_bytes())
    raw[len(raw) // 2] ^= 0x5A
    path = tmp / "bad.blf"
    path.write_bytes(bytes(raw))
    return path


def _empty_log(tmp: Path) -> Path:
    path = tmp / "empty.log"
    path.write_bytes(b"")
    return path


@pytest.mark.parametrize(
    ("make", "position"),
    [
        (_truncated_asc, r"line 301: truncated log"),
        (_corrupt_blf, r"byte \d+: (corrupt|truncated)"),
        (_empty_log, r"byte 0: empty log"),
    ],
    ids=["truncated-asc", "corrupt-blf", "empty-log"],
)
def test_bad_log_is_one_line_error_with_file_and_position_exit_2(
    tmp_path: Path, make, position: str  # noqa: ANN001
) -> None:
    import re

    path = make(tmp_path)
    done = _cli(str(path), "--into", "ecu")
    assert done.returncode == 2
    assert "Traceback" not in done.stderr and done.stdout == ""
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, done.stderr
    assert lines[0].startswith(f"emb-hil: error: {path}: ")
    assert re.search(position, lines[0]), lines[0]


@pytest.mark.parametrize(
    "argv",
    [["--into", "bus", "--speed", "0"], ["--into", "plant", "--tolerance", "x=1"],
     ["--into", "ecu", "--cycle-rule", "nope"], ["--into", "bus", "--max-loops", "0"]],
)
def test_bad_flags_are_one_line_errors(argv: list[str], capsys: pytest.CaptureFixture) -> None:
    try:
        code = main(["replay", str(FIG7), *argv])
    except SystemExit as stop:  # argparse's own errors (hil.cli: one line, exit 2)
        code = stop.code
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1, err
