"""`emb-hil run --fault SPEC`: fault injection in the real harness (processes, buses).

The realtime run uses the default bus (python-can-remote server, three node
processes); the determinism runs use ``--bus virtual`` (the nodes as threads), which
takes the other wrapping path (hil.run.loop for ThreadNodes).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import can
import pytest

from firmware_model.ecu_config import EcuConfig
from firmware_model.errors import InputError
from hil.nodes.factory import (
    ROLE_SALT,
    NodeOptions,
    add_node_arguments,
    check_fault_mode,
    options_from_args,
    wrap_node_bus,
)

REPO = Path(__file__).resolve().parents[3]
DROP_AT, DROP_COUNT = 40, 5  # ECU ACTIVE and idle; the step (and its load) starts at 50


def emb_hil(*args: str, timeout: float = 120.0) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "hil.cli", *args],
        capture_output=True, text=True, timeout=timeout, cwd=REPO,
    )


ATTEMPTS = 2  # realtime runs needed at most for one that is ACTIVE at the injection


def test_realtime_run_reports_the_dropped_force_frames_and_the_ecu_fault(tmp_path):
    # On a shared machine bus latency alone sometimes trips the ECU's sensor timeout
    # (documented in hil/run/summary.py); a run that is already in FAULT when the
    # drops start cannot show their reaction, so such a run is repeated (bounded).
    for attempt in range(ATTEMPTS):
        js = tmp_path / f"rt{attempt}.json"
        proc = emb_hil("run", "--scenario", "step", "--duration", "0.2", "--mode", "realtime",
                       "--fault", f"drop@CORNER_ClampForce:start={DROP_AT},count={DROP_COUNT}",
                       "--json", str(js), "--quiet")
        assert proc.returncode == 0, proc.stderr
        s = json.loads(js.read_text())
        if s["faults"]["reaction"]["ecu_state_before"] == "ACTIVE":
            break
    else:
        pytest.fail(f"ECU not ACTIVE at cycle {DROP_AT} in {ATTEMPTS} realtime runs")
    faults = s["faults"]
    assert faults["per_node"]["plant"] == {"dropped": DROP_COUNT}
    (inj,) = faults["injected"]  # only the corner sends ClampForce
    assert inj["node"] == "plant" and inj["affected"] == DROP_COUNT
    assert inj["first"]["cycle"] == DROP_AT and inj["last"]["cycle"] == DROP_AT + DROP_COUNT - 1
    force = s["frames"]["0x0B0"]
    assert force["sent"] - force["on_bus"] == DROP_COUNT  # the wire really lacks them
    assert force["lost"]["ecu"] == DROP_COUNT
    assert force["receiver_checks"]["ecu"]["timed_out_cycles"] >= DROP_COUNT
    r = faults["reaction"]
    timeout = EcuConfig().force_timeout_cycles
    assert r["injection_cycle"] == DROP_AT and r["ecu_state_before"] == "ACTIVE"
    assert r["ecu_reaction_state"] == "FAULT"
    # FAULT in the 3rd cycle without a force frame (+2); realtime: a frame late by one
    # period around the gap moves it by one cycle either way
    assert abs(r["ecu_reaction_after_cycles"] - (timeout - 1)) <= 1
    assert r["zero_voltage_after_cycles"] == r["ecu_reaction_after_cycles"]
    assert 0 <= r["reported_on_bus_cycle"] - r["ecu_reaction_cycle"] < 10
    if r["recovered_after_cycles"] is not None:
        # back to ACTIVE needs the gap plus 20 consecutive valid frames; in realtime a
        # late frame restarts that run, so recovery is not guaranteed within the run
        assert r["recovered_after_cycles"] >= DROP_COUNT + EcuConfig().fault_recovery_frames
    assert "FAULT" in [h["state"] for h in s["ecu_state_history"]]
    assert any("dropped 5" in line for line in proc.stdout.splitlines())


def _virtual_lockstep(tmp_path: Path, name: str, spec: str) -> dict:
    js = tmp_path / f"{name}.json"
    proc = emb_hil("run", "--scenario", "step", "--duration", "0.2", "--bus", "virtual",
                   "--fault", spec, "--json", str(js), "--quiet")
    assert proc.returncode == 0, proc.stderr
    return json.loads(js.read_text())


def _without_times(injected: list[dict]) -> list[dict]:
    out = []
    for f in injected:
        f = dict(f)
        for key in ("first", "last"):
            if f[key] is not None:
                f[key] = {k: v for k, v in f[key].items() if k != "t_ms"}
        out.append(f)
    return out


def test_same_seed_gives_the_same_faults_and_frames_in_lockstep(tmp_path):
    spec = "seed={}; flip@CORNER_ClampForce:start=60,p=0.3; counter@ECU_Status:mode=repeat"
    a = _virtual_lockstep(tmp_path, "a", spec.format(3))
    b = _virtual_lockstep(tmp_path, "b", spec.format(3))
    c = _virtual_lockstep(tmp_path, "c", spec.format(4))
    assert _without_times(a["faults"]["injected"]) == _without_times(b["faults"]["injected"])
    assert a["voltage_frames_sha256"] == b["voltage_frames_sha256"]
    assert a["faults"]["per_node"]["plant"]["flipped"] > 0
    assert a["faults"]["per_node"]["ecu"]["repeated"] == a["frames"]["0x180"]["sent"]
    # every flipped frame reaches the ECU and fails its CRC check
    assert (a["frames"]["0x0B0"]["receiver_checks"]["ecu"]["e2e_errors"]
            == a["faults"]["per_node"]["plant"]["flipped"])
    assert _without_times(c["faults"]["injected"]) != _without_times(a["faults"]["injected"])
    assert c["voltage_frames_sha256"] != a["voltage_frames_sha256"]


def test_a_receive_fault_on_motor_state_acts_at_the_ecu_not_at_the_vcus_clock(tmp_path):
    """The VCU takes CORNER_MotorState as its lockstep clock only (the DBC's receiver
    is the ECU): a dir=rx fault on it acts at the ECU alone."""
    run = _virtual_lockstep(tmp_path, "m", "seed=5; flip@CORNER_MotorState:dir=rx,p=0.5")
    nodes = {f["node"] for f in run["faults"]["injected"]}
    assert nodes == {"ecu"} and run["faults"]["per_node"]["ecu"]["flipped"] > 0
    assert run["faults"]["per_node"].get("vcu", {}) == {}  # nothing done at the VCU
    assert run["frames"]["0x0C0"]["receiver_checks"]["ecu"]["e2e_errors"] > 0


@pytest.mark.parametrize(
    "args, needle",
    [
        (["run", "--fault", "dorp@0x0B0"], "unknown fault kind 'dorp'"),
        (["run", "--fault", "drop@0x0B0:p=2"], "p=2 out of range"),
        (["run", "--mode", "lockstep", "--fault", "flip@0x0B0", "--fault", "drop@0x100"],
         "--mode lockstep"),
        (["node", "ecu", "--fault", "flip@NOPE", "--channel", "ws://127.0.0.1:9/"], "NOPE"),
        (["node", "plant", "--fault", "drop@ECU_VoltageCmd", "--channel", "ws://127.0.0.1:9/"],
         "--mode lockstep"),
    ],
)
def test_bad_fault_spec_or_loss_in_lockstep_is_one_line_exit_2(args, needle, capsys):
    from hil.cli import main

    assert main([*args, "--scenario", "step", "--duration", "0.05"]) == 2
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], err


def test_the_installed_cli_exits_2_on_loss_faults_in_lockstep():
    proc = emb_hil("run", "--scenario", "step", "--duration", "0.05",
                   "--fault", "drop@CORNER_ClampForce:start=10")
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "realtime" in proc.stderr, proc.stderr
    assert "Traceback" not in proc.stderr


def test_fault_options_travel_to_the_node_processes_and_back():
    specs = ("seed=7; drop@CORNER_ClampForce:start=5, count=2", "flip@0x0A0:p=0.5")
    opts = NodeOptions("step", faults=specs)
    parser = argparse.ArgumentParser()
    add_node_arguments(parser)
    back = options_from_args(parser.parse_args(opts.to_argv()))
    assert back.faults == specs and back.fault_plan == opts.fault_plan
    assert NodeOptions("step").to_argv() == NodeOptions("step", faults=()).to_argv()
    assert "--fault" not in " ".join(NodeOptions("step").to_argv())
    with pytest.raises(InputError, match="--fault"):
        NodeOptions("step", faults=("drop@0x0B0:burst=0",))


def test_lockstep_accepts_faults_that_keep_every_frame_and_rejects_loss():
    ok = ("flip@CORNER_ClampForce:p=0.1", "counter@0x0B0:mode=freeze", "stuck@0x0B0:value=5",
          "delay@0x0A0:ms=1", "drop@ECU_Status", "babble:id=0x7F0,n=2")
    for spec in ok:
        check_fault_mode(NodeOptions("step", faults=(spec,)), "lockstep")
    for spec in ("drop@0x0B0:start=3", "drop:p=0.01", "drop@0x180+0x100", "babble:id=0x0B0"):
        with pytest.raises(InputError, match="lockstep"):
            check_fault_mode(NodeOptions("step", faults=(spec,)), "lockstep")
        check_fault_mode(NodeOptions("step", faults=(spec,)), "realtime")


def test_each_role_draws_its_own_seeded_stream():
    assert sorted(ROLE_SALT) == ["ecu", "plant", "vcu"]  # the node roles, one name each
    assert len(set(ROLE_SALT.values())) == 3
    opts = NodeOptions("step", faults=("seed=11; drop@0x123:p=0.5",))

    def pattern(role: str) -> list[int]:
        inner = can.Bus(interface="virtual", channel=f"salt-{role}", receive_own_messages=True)
        bus = wrap_node_bus(inner, opts, role)
        try:
            for i in range(64):
                bus.send(can.Message(arbitration_id=0x123, data=bytes([i]), is_extended_id=False))
            got = []
            while (msg := inner.recv(0)) is not None:
                got.append(msg.data[0])
            return got
        finally:
            bus.shutdown()

    plant = pattern("plant")
    assert plant == pattern("plant")  # seeded: reproducible
    assert plant != pattern("ecu")  # per role: a different stream
    assert 10 < len(plant) < 54
    bare = can.Bus(interface="virtual", channel="salt-none")
    assert wrap_node_bus(bare, NodeOptions("step"), "plant") is bare  # no faults: untouched
    bare.shutdown()
