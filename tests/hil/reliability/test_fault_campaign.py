"""The safety campaign: seeded random fault plans in the real closed loop, every run
checked against the invariants of hil/reliability/invariants.py.

Cost (measured on the 2-core CI machine): one 700-cycle run of the loop is 0.15..0.4 s
(0.2..0.5 ms per cycle, more with babble), the checks ~2 ms; so the campaign test runs
300 plans of 400 cycles on 2 workers (about 25 s there).
"""

from __future__ import annotations

import copy
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from firmware_model.com_contract import (
    CONTRACT_FRAMES,
    CORNER_CLAMP_FORCE,
    CORNER_MOTOR_STATE,
    VCU_BRAKE_REQUEST,
    DriverStatus,
    EcuState,
    load_contract,
    period_cycles,
)
from hil.cli import main
from hil.faults.spec import KIND_KEYS, FaultPlan, parse_fault_spec
from hil.reliability.campaign import (
    SILENT,
    CampaignPlan,
    CampaignResult,
    draw_plan,
    draw_plans,
    reproduce_command,
    run_campaign,
    run_plan,
)
from hil.reliability.invariants import (
    ECU,
    HOLD_CYCLES,
    INVARIANTS,
    KNOWN_HOLES,
    RUN_COMPLETES,
    check_trace,
    force_margin_n,
)
from hil.reliability.loop import FaultLoop, LoopTrace, measure_reaction
from hil.reliability.report import RUN_CYCLES, run_experiment, target_frame

LOOP = FaultLoop(None)
NO_FAULT = parse_fault_spec("drop@ECU_Status:count=1")  # a plan for the checks; no invariant reads it
K = 500  # a cycle of the steady 10 kN brake application


@pytest.fixture(scope="module")
def nominal() -> LoopTrace:
    return LOOP.run(RUN_CYCLES)


def broken(trace: LoopTrace, invariant: str, plan: FaultPlan = NO_FAULT) -> list[int]:
    """The cycles in which ``invariant`` is broken (no exclusion or hole applied)."""
    inv = next(i for i in INVARIANTS if i.name == invariant)
    return [k for k, _text in inv.check(trace, plan)]


# ---------------------------------------------------------------------- generator


def test_plan_i_of_seed_s_is_always_the_same_string_in_any_process() -> None:
    specs = [draw_plan(7, i).spec for i in range(20)]
    assert specs == [draw_plan(7, i).spec for i in range(20)]
    assert specs != [draw_plan(8, i).spec for i in range(20)]
    code = ("from hil.reliability.campaign import draw_plan\n"
            "print('\\n'.join(draw_plan(7, i).spec for i in range(20)))")
    env = {**os.environ, "PYTHONHASHSEED": "12345"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                         timeout=120, check=True).stdout
    assert out.splitlines() == specs


def test_generated_plans_cover_every_kind_frame_node_and_key_and_faults_loop_accepts_each() -> None:
    plans = list(draw_plans(3, 300))
    faults = [f for p in plans for f in parse_fault_spec(p.spec).faults]
    assert {f.kind for f in faults} == set(KIND_KEYS)
    ids = {layout.frame_id: layout.name for layout in load_contract().frames}
    assert {ids[i] for f in faults for i in f.frame_ids} == set(CONTRACT_FRAMES)
    senders = {layout.sender for layout in load_contract().frames}
    assert {k for p in plans for k in p.kinds if k.startswith(SILENT)} == {f"{SILENT}:{s}" for s in senders}
    assert {len(p.kinds) for p in plans} == {1, 2, 3}
    keys = {key for p in plans for key in re.findall(r"[,:](\w+)=", p.spec)}
    assert {"start", "count", "every", "dir", "p", "burst", "ms", "jitter", "bits", "pos", "mode", "by",
            "id", "n", "dlc", "max", "s", "byte", "len", "shift", "width", "value"} <= keys
    assert len({f.start for f in faults}) > 100  # random start times
    for p in plans:  # what `emb-hil faults loop --fault SPEC --cycles 700` checks first
        _frame, k0 = target_frame(parse_fault_spec(p.spec))
        assert 0 <= k0 < RUN_CYCLES, p.spec


def test_a_silent_node_drops_every_frame_of_its_sender_from_one_cycle_on() -> None:
    plan = next(p for p in draw_plans(5, 200) if p.kinds == (f"{SILENT}:EMB_CORNER",))
    force, motor = parse_fault_spec(plan.spec).faults  # drop@CORNER_ClampForce, drop@CORNER_MotorState
    k0 = force.start
    assert force.count is None and motor.count is None and force.kind == motor.kind == "drop"
    assert k0 <= period_cycles(CORNER_MOTOR_STATE) * motor.start < k0 + period_cycles(CORNER_MOTOR_STATE)
    trace = LOOP.with_plan(plan.spec).run(RUN_CYCLES)
    assert trace.ecu_rx_valid[CORNER_CLAMP_FORCE][k0 - 1] and not trace.ecu_rx_valid[CORNER_CLAMP_FORCE][k0:].any()
    assert not trace.ecu_rx_valid[CORNER_MOTOR_STATE][k0 + period_cycles(CORNER_MOTOR_STATE):].any()


# ---------------------------------------------------------------------- each invariant can fail


def test_the_fault_free_run_keeps_every_invariant(nominal: LoopTrace) -> None:
    findings, excluded = check_trace(nominal, NO_FAULT)
    assert findings == [] and excluded == []


def test_drive_with_the_driver_not_active_is_caught(nominal: LoopTrace) -> None:
    tr = copy.deepcopy(nominal)
    tr.corner_driver_status[K] = DriverStatus.WATCHDOG
    assert broken(tr, "corner_drives_only_when_active") == [K]


def test_a_voltage_other_than_the_accepted_command_is_caught(nominal: LoopTrace) -> None:
    tr = copy.deepcopy(nominal)
    tr.corner_voltage_raw[K] += 100
    tr.corner_cmd_enable[K + 1] = 0  # the command of K + 1 said stop; the corner drives on
    assert broken(tr, "corner_drive_follows_accepted_command") == [K, K + 1]


@pytest.mark.parametrize("said_0", [HOLD_CYCLES, HOLD_CYCLES + 1, 10])
def test_drive_after_the_ecu_said_0_is_caught_beyond_the_watchdog_hold(nominal: LoopTrace, said_0: int) -> None:
    tr = copy.deepcopy(nominal)
    tr.ecu_drive_enable[K - said_0 + 1 : K + 1] = 0  # the ECU said 0 for said_0 cycles up to K
    expected = list(range(K - said_0 + 1 + HOLD_CYCLES, K + 1))
    assert broken(tr, "no_drive_after_ecu_stop") == expected


def test_a_command_the_ecu_never_sent_is_caught(nominal: LoopTrace) -> None:
    tr = copy.deepcopy(nominal)
    tr.corner_cmd_voltage_raw[K] = 2399
    assert broken(tr, "corner_command_from_ecu") == [K]


def test_a_force_not_received_or_never_sent_is_caught(nominal: LoopTrace) -> None:
    tr = copy.deepcopy(nominal)
    tr.ecu_force_raw[K] += 7  # changed without a frame carrying it (K + 1: the true value again)
    tr.ecu_force_raw[K + 5] = tr.ecu_rx_force_raw[K + 5] = 31_337  # accepted, but never sent
    assert broken(tr, "ecu_force_from_accepted_frame") == [K, K + 5]


@pytest.mark.parametrize("invariant, frame, timeout", [
    ("force_loss_reaches_fault", CORNER_CLAMP_FORCE, ECU.force_timeout_cycles),
    ("motor_state_loss_reaches_fault", CORNER_MOTOR_STATE, ECU.motor_state_timeout_cycles),
    ("request_loss_leaves_active", VCU_BRAKE_REQUEST, ECU.request_timeout_cycles),
])
def test_a_lost_input_without_its_reaction_is_caught_at_its_timeout(
    nominal: LoopTrace, invariant: str, frame: str, timeout: int
) -> None:
    tr = copy.deepcopy(nominal)
    k = K + 1  # just after a 10 ms frame
    tr.ecu_rx_valid[frame][k : k + timeout] = False  # the ECU stays ACTIVE in the copy
    next_frame = k + timeout + int(np.argmax(tr.ecu_rx_valid[frame][k + timeout :]))
    assert broken(tr, invariant) == list(range(k + timeout - 1, next_frame))
    tr.ecu_rx_valid[frame][k + timeout - 1] = True  # one cycle short of the timeout
    assert broken(tr, invariant) == []


def test_the_real_loop_faults_on_a_force_loss_it_cannot_estimate() -> None:
    """Force lost at cycle 5, before the request (10 ms): no estimate, FAULT + 0 V."""
    tr = LOOP.with_plan("drop@CORNER_ClampForce:start=5").run(100)
    assert broken(tr, "force_loss_reaches_fault") == []
    assert (tr.ecu_state[7:] == EcuState.FAULT).all() and (tr.corner_voltage_raw[8:] == 0).all()


def test_a_force_over_the_request_margin_is_caught(nominal: LoopTrace) -> None:
    tr = copy.deepcopy(nominal)
    margin = force_margin_n(tr.request_raw)
    tr.clamp_force_n[K] = tr.request_raw[K] + margin[K] + 1.0
    tr.clamp_force_n[K + 1] = tr.request_raw[K + 1] + margin[K + 1] - 1.0
    assert broken(tr, "force_within_request_margin") == [K]
    assert margin[K] == ECU.stiffness_tolerance_n + (10_000 >> ECU.stiffness_tolerance_rel_log2)


def test_an_exception_in_a_run_is_a_violation_naming_its_plan() -> None:
    out = run_plan(CampaignPlan(0, "drop@CORNER_ClampForce:start=x", ()), 50)
    (v,) = out.violations
    assert v.invariant == RUN_COMPLETES and v.spec == "drop@CORNER_ClampForce:start=x"
    assert "InputError" in v.text and v.first_cycle == -1


# ---------------------------------------------------------------------- known holes, exclusions


def test_the_documented_command_latency_hole_shows_up_as_a_named_violation() -> None:
    """docs/reliability.md: a constant 20 ms delay of ECU_VoltageCmd is not seen by E2E."""
    out = run_plan(CampaignPlan(0, "delay@ECU_VoltageCmd:ms=20", ()), RUN_CYCLES)
    assert [(v.invariant, v.known_hole) for v in out.violations] == [("no_drive_after_ecu_stop", "command_latency")]
    assert out.violations[0].n_cycles > 0


def test_a_replayed_stale_command_drives_the_motor_while_the_ecu_is_in_fault() -> None:
    """Found by the campaign (seed 1, plan 10 of the 200 first): the repeat fault re-sends
    the ECU_VoltageCmd of cycle 438 (DriveEnable 1, 5.22 V) in every window; at cycle 582
    its counter fits, the corner accepts it and drives (3 cycles per accepted replay: the
    frame and the watchdog's hold) while the ECU is in FAULT."""
    spec = ("seed=370142962; flip@CORNER_MotorState:start=54,count=13,pos=35,p=0.606; "
            "counter@ECU_VoltageCmd:start=438,count=13,every=48,mode=repeat")
    out = run_plan(CampaignPlan(0, spec, ()), RUN_CYCLES)
    (v,) = out.violations
    assert (v.invariant, v.known_hole, v.first_cycle) == ("no_drive_after_ecu_stop", "stale_command_replay", 582)


def test_a_stuck_force_sensor_is_an_explicit_exclusion_not_a_silent_pass() -> None:
    out = run_plan(CampaignPlan(0, "stuck@CORNER_ClampForce:start=400,value=11000", ()), RUN_CYCLES)
    assert out.violations == ()
    assert out.excluded == (("stuck_force_sensor", "ecu_force_from_accepted_frame", 1),)


# ---------------------------------------------------------------------- campaign


@pytest.fixture(scope="module")
def campaign() -> CampaignResult:
    return run_campaign(300, seed=2026, cycles=400, workers=2)


def test_a_campaign_of_300_plans_breaks_no_invariant_that_no_known_hole_explains(campaign: CampaignResult) -> None:
    assert campaign.runs == 300 and set(campaign.kinds_drawn) == {*KIND_KEYS, SILENT}
    unexplained = [(v.invariant, v.spec) for v in campaign.violations if v.known_hole is None]
    assert campaign.unknown_violations == 0, unexplained
    assert campaign.violations_by_invariant[RUN_COMPLETES] == 0
    assert set(campaign.known_by_hole) == {h.name for h in KNOWN_HOLES}
    assert campaign.total_violations > 0  # the named holes do show up
    # a force lost mid-brake: the contract's estimated braking, an exclusion counted as such
    assert campaign.excluded_by_rule["estimated_braking"] > 0


def test_a_campaign_violation_is_reproduced_by_its_faults_loop_command(campaign: CampaignResult, tmp_path: Path) -> None:
    v = campaign.violations[0]
    assert v.command == reproduce_command(v.spec, 400) == f'emb-hil faults loop --fault "{v.spec}" --cycles 400'
    # the command's own run, through the CLI: its JSON reaction is the campaign run's
    trace = FaultLoop(None).with_plan(v.spec).run(v.cycles)
    out = tmp_path / "loop.json"
    assert main(["faults", "loop", "--fault", v.spec, "--cycles", str(v.cycles), "--json", str(out)]) == 0
    frame, k0 = target_frame(parse_fault_spec(v.spec))
    row = json.loads(out.read_text())
    expected = measure_reaction(v.spec, frame, k0, trace).row()
    for key in ("reaction_cycles", "detect_cycles", "unwanted_drive_cycles", "lost_drive_cycles", "final_state"):
        assert row[key] == expected[key], key
    # and the invariants on the trace `faults loop` ran give the same finding
    _reaction, loop_trace, _nominal = run_experiment(v.spec, v.cycles)
    findings, _ = check_trace(loop_trace, parse_fault_spec(v.spec))
    assert any((f.invariant, f.first_cycle, f.n_cycles) == (v.invariant, v.first_cycle, v.n_cycles) for f in findings)


# ---------------------------------------------------------------------- command line


def test_faults_campaign_prints_the_summary_writes_json_and_exits_1_on_a_violation(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "c.json"
    argv = ["faults", "campaign", "--plans", "6", "--seed", "2026", "--cycles", "400", "--workers", "2",
            "--json", str(out)]
    code = main(argv)
    doc = json.loads(out.read_text())
    assert doc["plans"] == doc["runs"] == 6 and doc["cycles"] == 400 and doc["seed"] == 2026
    assert set(doc["violations_by_invariant"]) == {i.name for i in INVARIANTS}
    assert code == (1 if doc["violations"] else 0)
    text = capsys.readouterr().out
    assert "6 runs of 400 cycles" in text and "force_within_request_margin" in text
    for v in doc["first_violations"]:
        assert v["command"] in text or len(doc["first_violations"]) > 10


def test_faults_campaign_exit_codes_follow_the_violations_and_allow_known() -> None:
    # plan 0 of seed 92 delays ECU_VoltageCmd (5.6 + 4.9 ms) and silences the corner: the
    # named command_latency hole; plan 0 of seed 12 silences the ECU: watchdog, no violation
    assert draw_plan(92, 0, 400).spec.split("; ")[1].startswith("delay@ECU_VoltageCmd")
    assert draw_plan(12, 0, 400).kinds == (f"{SILENT}:EMB_ECU",)
    base = ["faults", "campaign", "--plans", "1", "--cycles", "400", "--workers", "1", "--seed"]
    assert main([*base, "92"]) == 1
    assert main([*base, "92", "--allow-known"]) == 0
    assert main([*base, "12"]) == 0


@pytest.mark.parametrize("argv, fragment", [
    (["--plans", "0"], "--plans 0: must be in [1, 100000]"),
    (["--workers", "0"], "--workers 0"),
    (["--cycles", "5"], "--cycles 5"),
    (["--seed", "-1"], "--seed -1"),
    (["--plans", "100000", "--cycles", "700"], "at most 20,000,000 cycles"),
    (["--json", "/nonexistent-dir/x.json"], "--json /nonexistent-dir/x.json"),
])
def test_bad_campaign_input_is_one_line_and_exit_2_before_any_run(
    argv: list[str], fragment: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["faults", "campaign", *argv]) == 2
    err = capsys.readouterr().err
    assert fragment in err and err.count("\n") == 1 and err.startswith("emb-hil: error: ")


def test_progress_goes_to_stderr_as_plain_lines_off_a_terminal(tmp_path: Path) -> None:
    proc = subprocess.run([sys.executable, "-m", "hil.cli", "faults", "campaign", "--plans", "30",
                           "--cycles", "200", "--workers", "2", "--seed", "9"],
                          check=False, capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert proc.returncode in (0, 1), proc.stderr
    assert "\r" not in proc.stderr and "\r" not in proc.stdout
    assert all(line.startswith("emb-hil faults campaign: ") for line in proc.stderr.splitlines())
    assert "30 runs of 200 cycles" in proc.stdout
