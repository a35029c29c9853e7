"""`emb-hil run --ecu c`: the C firmware as the ECU node process, in lockstep over the
default bus, sends the ECU_VoltageCmd frames the Python ECU sends in the one-process
closed loop (the summary's reference), in every scenario, and with every ECU controller
the C firmware implements (``--controller``). Real processes and bus."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from firmware_model.controllers import C_ECU_CONTROLLERS, DEFAULT_CONTROLLER
from firmware_model.ecu_c import c_ecu_unavailable
from hil.scenarios import SCENARIOS

pytestmark = pytest.mark.skipif(c_ecu_unavailable() is not None,
                                reason=str(c_ecu_unavailable()))


def emb_hil(*args: str, cwd) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "hil.cli", *args], cwd=cwd, capture_output=True,
                          text=True, timeout=300, stdin=subprocess.DEVNULL)


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_the_c_ecu_node_in_lockstep_sends_the_python_models_frames(tmp_path, name):
    proc = emb_hil("run", "--scenario", name, "--duration", "0.3", "--ecu", "c", "--quiet",
                   "--json", "s.json", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((tmp_path / "s.json").read_text())
    assert summary["ok"] and summary["ecu_impl"] == "c"
    assert summary["nodes"]["ecu"]["impl"] == "c"
    metrics = summary["metrics"]
    assert metrics["voltage_frames_equal_closed_loop"], metrics["first_differing_cycle"]
    assert summary["cycles_completed"] == 300


def test_the_c_ecu_node_runs_every_c_controller_bit_exact(tmp_path):
    """Each controller's run equals the Python ECU with that controller (the reference is
    per controller), and the controllers' frames differ from each other, so each ran its
    own law (0.3 s: in the first 0.2 s all three command only 0 V and 20 V)."""
    digests = {}
    for controller in sorted(C_ECU_CONTROLLERS):
        out = tmp_path / controller
        out.mkdir()
        proc = emb_hil("run", "--scenario", "paper-fig7", "--duration", "0.3", "--ecu", "c",
                       "--controller", controller, "--quiet", "--json", "s.json", cwd=out)
        assert proc.returncode == 0, proc.stderr
        summary = json.loads((out / "s.json").read_text())
        assert summary["ok"] and summary["nodes"]["ecu"]["impl"] == "c"
        assert summary["cycles_completed"] == 300
        metrics = summary["metrics"]
        assert metrics["voltage_frames_equal_closed_loop"], (controller, metrics["first_differing_cycle"])
        digests[controller] = summary["voltage_frames_sha256"]
    assert DEFAULT_CONTROLLER in digests and len(set(digests.values())) == len(digests), digests


def test_an_unknown_ecu_implementation_is_one_line_and_exit_2(tmp_path):
    proc = emb_hil("run", "--ecu", "fortran", cwd=tmp_path)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert "--ecu" in proc.stderr.strip().splitlines()[-1]
    proc = emb_hil("node", "ecu", "--impl", "fortran", cwd=tmp_path)
    assert proc.returncode == 2 and "--impl" in proc.stderr.strip().splitlines()[-1]
    assert list(tmp_path.iterdir()) == []
