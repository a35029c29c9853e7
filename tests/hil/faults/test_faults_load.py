"""Load: a babbling node floods the real bus with unrelated frames at 5x the
contract's worst-case load while `emb-hil run` runs in lockstep.

The flood (hil.faults.babbler.Babbler, 8.4 frames of 8 bytes per ms = 5 x 45.3 %) joins
the bus the run uses (--channel: the default emb-mesh directory, or a python-can-remote
server), bounded in count and time. The nodes' acceptance filters keep it out of their
receive queues (as a CAN controller's hardware filter does); the recorder takes all. The
lockstep run must keep every cycle: its voltage frames stay identical to the one-process
closed loop, no frame is lost, nothing crashes, and nothing is left running.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from hil.bus.selection import BusSpec, close_bus, id_filters, open_bus
from hil.bus.managed import start_managed_bus
from hil.bus.load import bus_load
from hil.faults.babbler import Babbler, frames_per_ms_for_load
from hil.process.supervisor import Supervisor
from firmware_model.com_contract import load_contract


@pytest.mark.timeout(240)
@pytest.mark.parametrize("bus", ["emb-mesh", "remote"])
def test_lockstep_keeps_every_cycle_under_five_times_the_bus_load(tmp_path: Path, bus: str) -> None:
    nominal = bus_load(load_contract()).total_worst
    per_ms = frames_per_ms_for_load(5 * nominal)
    assert 8 < per_ms < 9
    out = tmp_path / "run.json"
    with Supervisor(tmp_path) as sup:
        server = start_managed_bus(BusSpec(interface=bus), sup)
        flood_bus = open_bus(server.spec(), can_filters=id_filters([0x7FF]))  # receives nothing
        babbler = Babbler(flood_bus, per_ms=per_ms, max_s=120, max_frames=2_000_000, seed=1)
        babbler.start()
        try:
            run = subprocess.run(
                [sys.executable, "-m", "hil.cli", "run", "--mode", "lockstep", "--scenario", "paper-fig7",
                 "--duration", "1", *server.spec().to_argv(), "--json", str(out), "--quiet"],
                capture_output=True, text=True, timeout=200,
            )
        finally:
            babbler.stop()
            babbler.join(5)
            close_bus(flood_bus)
            server.stop()
    assert run.returncode == 0, run.stderr
    summary = json.loads(out.read_text())
    assert summary["ok"] and summary["cycles_completed"] == 1000
    assert summary["metrics"]["voltage_frames_equal_closed_loop"] is True
    for ident in ("0x0A0", "0x0B0", "0x0C0", "0x100", "0x180"):  # the contract's frames
        frame = summary["frames"][ident]
        assert frame["lost_counter_gaps"] == 0 and frame["e2e_crc_errors"] == 0, ident
    assert babbler.sent > 1000 and babbler.errors == 0  # the flood really ran alongside
    assert not babbler.is_alive()


def test_babbler_is_bounded_in_count_and_in_time() -> None:
    import can

    tx = can.Bus(interface="virtual", channel="babbler-bounds", receive_own_messages=False)
    rx = can.Bus(interface="virtual", channel="babbler-bounds", receive_own_messages=False)
    by_count = Babbler(tx, per_ms=50, max_frames=500, max_s=60)
    by_count.start()
    by_count.join(30)
    assert not by_count.is_alive() and by_count.sent == 500
    by_time = Babbler(tx, per_ms=1, max_frames=10_000_000, max_s=0.2)
    by_time.start()
    by_time.join(30)
    assert not by_time.is_alive() and 0 < by_time.sent <= 1 + 0.2 * 1000 * 1 + 1
    got = 0
    while rx.recv(0) is not None:
        got += 1
    assert got == by_count.sent + by_time.sent
    with pytest.raises(ValueError):
        Babbler(tx, per_ms=1000)
    tx.shutdown()
    rx.shutdown()
