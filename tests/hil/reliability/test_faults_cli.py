"""`emb-hil faults loop|e2e`: the command line of the fault experiments."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from hil.cli import main


def test_faults_loop_writes_the_reaction_and_a_plot(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out_json, png = tmp_path / "r.json", tmp_path / "r.png"
    code = main(["faults", "loop", "--fault", "drop@CORNER_ClampForce:start=400", "--cycles", "450",
                 "--json", str(out_json), "--plot", str(png)])
    assert code == 0
    row = json.loads(out_json.read_text())
    # braking on the estimated force from the 3rd cycle on (no FAULT)
    assert row["degraded_cycles"] == 2 and row["reaction_cycles"] is None
    assert row["frame"] == "CORNER_ClampForce" and row["final_state"] == "DEGRADED"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "degraded_cycles    2" in capsys.readouterr().out


@pytest.mark.parametrize(
    "argv, fragment",
    [
        (["faults", "loop", "--fault", "explode"], "unknown fault kind"),
        (["faults", "loop", "--fault", "drop"], "must name exactly one frame"),
        (["faults", "loop", "--fault", "drop@CORNER_ClampForce:start=900"], "outside the run"),
        (["faults", "loop", "--fault", "drop@ECU_Status", "--cycles", "5"], "--cycles 5"),
        (["faults", "e2e", "--trials", "10"], "--trials 10"),
    ],
)
def test_bad_fault_arguments_exit_2_with_one_line(
    argv: list[str], fragment: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert fragment in err and err.count("\n") == 1 and err.startswith("emb-hil: error: ")


def test_faults_e2e_exhaustive_finds_nothing_missed(tmp_path: Path) -> None:
    out_json = tmp_path / "e2e.json"
    assert main(["faults", "e2e", "--trials", "2000", "--max-weight", "1", "--json", str(out_json)]) == 0
    doc = json.loads(out_json.read_text())
    assert len(doc["exhaustive"]) == 5 and all(r["missed"] == 0 for r in doc["exhaustive"])
    assert len(doc["random"]) == 5 and all(r["trials"] == 2000 for r in doc["random"])
