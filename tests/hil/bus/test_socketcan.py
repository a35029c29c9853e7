"""`emb-hil run --bus socketcan --channel vcan0`: only where Linux SocketCAN and vcan0 exist."""

from __future__ import annotations

import dataclasses
import json
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from hil.sim.closed_loop import run_closed_loop
from hil.sim.loop_adapter import FullEcuCycle
from hil.run.summary import voltage_digest
from hil.scenarios import get_scenario

REPO = Path(__file__).resolve().parents[3]


def _vcan0_reason() -> str | None:
    """None when a raw CAN socket can bind vcan0, else why not."""
    if not hasattr(socket, "AF_CAN"):
        return "this Python/OS has no AF_CAN (SocketCAN is Linux-only)"
    try:
        with socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW) as sock:
            sock.bind(("vcan0",))
    except OSError as err:
        return (f"SocketCAN vcan0 unavailable ({err.strerror}); create it with "
                "`ip link add dev vcan0 type vcan && ip link set up vcan0`")
    return None


REASON = _vcan0_reason()
pytestmark = pytest.mark.skipif(REASON is not None, reason=REASON or "")


def test_lockstep_over_vcan0_matches_the_closed_loop(tmp_path):
    js = tmp_path / "s.json"
    proc = subprocess.run(
        [sys.executable, "-m", "hil.cli", "run", "--scenario", "step", "--duration", "0.1",
         "--bus", "socketcan", "--channel", "vcan0", "--json", str(js), "--log",
         str(tmp_path / "s.asc")],
        cwd=REPO, capture_output=True, text=True, timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    adapter = FullEcuCycle()
    run_closed_loop(dataclasses.replace(get_scenario("step"), duration_s=0.1), adapter)
    summary = json.loads(js.read_text())
    assert summary["voltage_frames_sha256"] == voltage_digest(adapter.voltage_frames)
    assert summary["bus"] == "socketcan vcan0"
