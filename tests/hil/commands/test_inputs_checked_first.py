"""Every command checks all of its inputs and outputs before any work (hil/outputs.py).

A refused command prints one line naming the input and what is wrong, exits 2, prints
nothing on stdout (the work would), starts no process and writes no file; the files it
was given stay as they were. Real `emb-hil` processes, real files.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from firmware_model.errors import InputError
from hil.outputs import LOG, PLOT, PathCheck, check_number
from hil.replay.reference_logs import reference_logs

REPO = Path(__file__).resolve().parents[3]
FIG7 = next(path for entry, path in reference_logs() if entry["file"] == "paper-fig7.asc")


def emb_hil(*args: object, cwd: Path, timeout: float = 240.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "hil.cli", *map(str, args)], cwd=cwd,
                          capture_output=True, text=True, timeout=timeout, stdin=subprocess.DEVNULL)


def refused(proc: subprocess.CompletedProcess[str], *fragments: str) -> str:
    """Assert exit 2, one stderr line containing ``fragments``, nothing on stdout."""
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr and len(lines) == 1, proc.stderr
    assert proc.stdout == "", proc.stdout
    for fragment in fragments:
        assert fragment in lines[0], lines[0]
    return lines[0]


def snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file()}


# -- outputs that would destroy each other or the user's files -------------------------


@pytest.mark.parametrize("argv, fragment", [
    (["run", "--log", "X.log", "--json", "X.log"], "--json X.log: same file as --log X.log"),
    (["run", "--log", "X.asc", "--log", "./X.asc"], "same file as --log X.asc"),
    (["run", "--json", "s.json", "--plot", "s.json"], "unsupported suffix '.json' for a plot"),
    (["run", "--params", "p.toml", "--json", "p.toml"], "is the input --params p.toml"),
    (["run", "--json", "link.json", "--plot", "target.png"],
     "--plot target.png: same file as --json link.json"),
    (["sim", "--params", "p.toml", "--json", "p.toml"], "is the input --params p.toml"),
    (["openloop", "--params", "p.toml", "--plot", "p.png", "--json", "p.png"],
     "--plot p.png: same file as --json p.png"),
    (["replay", FIG7, "--into", "ecu", "--json", FIG7], "is the input LOG"),
    (["faults", "report", "--json", "r.md", "--markdown", "r.md"], "same file as --json r.md"),
    (["fixedpoint", "report", "--params", "p.toml", "--json", "p.toml"], "is the input"),
    (["fuzzy", "build", "--design", "d.h", "--out", "d.json"], "is the input --design d.h"),
    (["dbc", "report", "--dbc", "X.log", "--json", "X.log"], "is the input --dbc X.log"),
])
def test_outputs_that_collide_are_refused_and_nothing_is_touched(tmp_path, argv, fragment):
    params = (REPO / "plant" / "data" / "emb_default.toml").read_text()
    (tmp_path / "p.toml").write_text(params)
    (tmp_path / "X.log").write_text("my CAN log\n")
    (tmp_path / "target.png").write_bytes(b"my plot")
    (tmp_path / "d.h").write_text((REPO / "firmware_model" / "fuzzy_design.toml").read_text())
    (tmp_path / "link.json").symlink_to(tmp_path / "target.png")  # another name of target.png
    before = snapshot(tmp_path)
    refused(emb_hil(*argv, cwd=tmp_path), fragment)
    assert snapshot(tmp_path) == before


def test_a_hard_link_is_the_same_file(tmp_path):
    (tmp_path / "a.asc").write_text("keep me\n")
    os.link(tmp_path / "a.asc", tmp_path / "b.asc")
    refused(emb_hil("run", "--log", "a.asc", "--log", "b.asc", cwd=tmp_path), "same file as")
    assert (tmp_path / "a.asc").read_text() == "keep me\n"


# -- outputs that cannot be written, refused before the work ---------------------------


BAD_OUTPUTS = [  # {ext}: the output's own suffix
    ("missing/dir/s{ext}", "directory missing/dir does not exist"),
    ("/proc/x{ext}", "directory /proc is not writable"),
    (".", "is a directory"),
]


@pytest.mark.parametrize("path, fragment", BAD_OUTPUTS)
@pytest.mark.parametrize("argv, ext", [
    (["run", "--json"], ".json"),
    (["run", "--log", "ok.asc", "--log"], ".asc"),
    (["run", "--plot"], ".png"),
    (["sim", "--json"], ".json"),
    (["openloop", "--json"], ".json"),
    (["replay", FIG7, "--into", "ecu", "--json"], ".json"),
    (["replay", FIG7, "--into", "bus", "--json"], ".json"),
    (["faults", "loop", "--fault", "drop@ECU_Status", "--json"], ".json"),
    (["faults", "e2e", "--json"], ".json"),
    (["faults", "report", "--markdown"], ".md"),
    (["faults", "load", "--json"], ".json"),
    (["fixedpoint", "report", "--json"], ".json"),
    (["node", "ecu", "--channel", "mesh", "--stats"], ".json"),
    (["bench", "controller", "--json"], ".json"),
    (["bench", "startup", "--json"], ".json"),
    (["dbc", "report", "--json"], ".json"),
])
def test_an_output_that_cannot_be_written_is_refused_before_any_work(tmp_path, argv, ext, path,
                                                                      fragment):
    proc = emb_hil(*argv, path.format(ext=ext), cwd=tmp_path)
    refused(proc, fragment)
    assert list(tmp_path.iterdir()) == []  # no output, no log, no bus directory (node)


@pytest.mark.parametrize("argv, fragment", [
    (["run", "--plot", "x.xyz"], "--plot x.xyz: unsupported suffix '.xyz' for a plot"),
    (["run", "--log", "x.txt"], "--log x.txt: unsupported suffix '.txt' for a log"),
    (["sim", "--plot", "x"], "unsupported suffix '(none)' for a plot"),
    (["openloop", "--plot", "x.xyz"], "unsupported suffix"),
    (["replay", FIG7, "--into", "plant", "--plot", "x.txt"], "unsupported suffix"),
    (["faults", "loop", "--fault", "drop@ECU_Status", "--plot", "x.doc"], "unsupported suffix"),
])
def test_an_unknown_suffix_is_refused_before_any_work(tmp_path, argv, fragment):
    refused(emb_hil(*argv, cwd=tmp_path), fragment)
    assert snapshot(tmp_path) == {}


@pytest.mark.parametrize("argv, fragment", [
    (["run", "--params", "nope.toml"], "--params nope.toml: no such file"),
    (["run", "--tables", "."], "--tables .: is a directory"),
    (["sim", "--params", "nope.toml"], "nope.toml"),
    (["replay", "nope.asc", "--into", "ecu"], "LOG nope.asc: no such file"),
    (["replay", FIG7, "--into", "ecu", "--tables", "nope.json"], "--tables nope.json: no such file"),
    (["fixedpoint", "report", "--design", "nope.toml"], "--design nope.toml: no such file"),
    (["fuzzy", "check", "--table", "nope.json"], "--table nope.json: no such file"),
    (["node", "ecu", "--channel", "mesh", "--params", "nope.toml"], "--params nope.toml"),
    (["dbc", "report", "--dbc", "nope.dbc"], "--dbc nope.dbc: no such file"),
    (["dbc", "check", "nope.dbc"], "file nope.dbc: no such file"),
])
def test_a_missing_input_is_refused_before_any_work(tmp_path, argv, fragment):
    refused(emb_hil(*argv, cwd=tmp_path), fragment)


# -- numbers: finite and in range ------------------------------------------------------


@pytest.mark.parametrize("argv, fragment", [
    (["run", "--stall-timeout", "-5"], "--stall-timeout -5.0: must be in (0, 3600] s"),
    (["run", "--stall-timeout", "nan"], "--stall-timeout nan: must be a finite number"),
    (["run", "--duration", "inf"], "--duration inf: must be a finite number"),
    (["run", "--duration", "0"], "--duration 0.0: must be in (0, 3600] s"),
    (["run", "--spin", "nan"], "--spin nan"),
    (["run", "--rt-priority", "100"], "--rt-priority 100: must be in [0, 99]"),
    (["node", "vcu", "--channel", "mesh", "--max-wall", "nan"], "--max-wall nan"),
    (["node", "vcu", "--channel", "mesh", "--max-wall", "-1"], "--max-wall -1.0: must be > 0 s"),
    (["node", "ecu", "--channel", "mesh", "--lockstep-spin", "nan"], "--lockstep-spin nan"),
    (["openloop", "--dt", "nan"], "--dt nan"),
    (["openloop", "--dt", "0.002"], "--dt 0.002: must be in (0, 0.001) s"),
    (["replay", FIG7, "--into", "bus", "--speed", "inf"], "--speed inf"),
    (["replay", FIG7, "--into", "bus", "--max-duration", "nan"], "--max-duration nan"),
    (["replay", FIG7, "--into", "bus", "--start-delay", "nan"], "--start-delay nan"),
    (["replay", FIG7, "--into", "bus", "--spin-ms", "-1"], "--spin-ms -1.0"),
    (["faults", "loop", "--fault", "drop@ECU_Status", "--cycles", "5"], "--cycles 5"),
    (["faults", "report", "--trials", "10"], "--trials 10: must be >= 1000"),
    (["faults", "e2e", "--trials", "10"], "--trials 10"),
    (["faults", "load", "--load-factor", "nan"], "--load-factor nan"),
    (["faults", "load", "--duration", "-3"], "--duration -3.0"),
    (["bench", "startup", "--repeat", "0"], "--repeat 0"),
])
def test_a_number_out_of_range_or_not_finite_is_refused(tmp_path, argv, fragment):
    refused(emb_hil(*argv, cwd=tmp_path), fragment)
    assert not (tmp_path / "mesh").exists()


# -- the checks themselves -------------------------------------------------------------


def test_character_devices_pass_as_outputs_also_twice(tmp_path):
    PathCheck().output("--json", "/dev/full").output("--markdown", "/dev/null") \
        .output("--other", "/dev/null").check()
    (tmp_path / "full.asc").symlink_to("/dev/full")  # a log's format is its name's suffix
    PathCheck().output("--log", tmp_path / "full.asc", LOG).check()
    with pytest.raises(InputError, match="unsupported suffix"):
        PathCheck().output("--log", "/dev/full", LOG).check()


def test_an_existing_output_that_is_read_only_is_refused(tmp_path):
    if os.geteuid() == 0:
        pytest.skip("root writes read-only files")
    ro = tmp_path / "ro.json"
    ro.write_text("{}")
    ro.chmod(0o444)
    with pytest.raises(InputError, match="ro.json: not writable"):
        PathCheck().output("--json", ro).check()


def test_the_probe_of_a_directory_leaves_nothing_behind(tmp_path):
    PathCheck().output("--json", tmp_path / "a.json").output("--plot", tmp_path / "a.png", PLOT) \
        .check()
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("value", [float("nan"), float("inf"), -float("inf"), -1.0])
def test_check_number_refuses_what_is_not_finite_or_in_range(value):
    with pytest.raises(InputError, match="--x"):
        check_number("--x", value, 0.0, 10.0)
    check_number("--x", 10.0, 0.0, 10.0)
    with pytest.raises(InputError, match=r"must be in \(0, 10\)"):
        check_number("--x", 10.0, 0.0, 10.0, lo_open=True, hi_open=True)
