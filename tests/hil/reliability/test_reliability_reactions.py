"""Measured reactions of the real ECU and corner to injected bus faults (in one process)."""

from __future__ import annotations

import numpy as np
import pytest

from firmware_model.com_contract import DriverStatus, EcuState
from firmware_model.ecu_config import EcuConfig
from hil.sim.closed_loop import DEFAULT_SIM_CONTROLLER, make_controller, run_closed_loop
from hil.reliability.loop import FaultLoop
from hil.reliability.report import EXPERIMENTS, run_experiment
from hil.sim.metrics import SETTLING_BAND
from hil.scenarios import StepScenario
from firmware_model.corner_com import CornerComConfig

ECU = EcuConfig()
CORNER = CornerComConfig()
FORCE_TIMEOUT = ECU.force_timeout_cycles  # 3: FAULT in the 3rd cycle without a valid frame
STATUS_EVERY = ECU.status_period_cycles


LOOP = FaultLoop(None)  # parameters and controller tables loaded once for the module


@pytest.fixture(scope="module")
def nominal():
    return LOOP.run(700)


def react(spec: str, nominal):  # noqa: ANN001, ANN201
    reaction, trace, _ = run_experiment(spec, 700, nominal, LOOP)
    return reaction, trace


def test_fault_free_loop_brakes_to_the_request_and_stays_active(nominal) -> None:  # noqa: ANN001
    assert (nominal.ecu_state[10:] == EcuState.ACTIVE).all()
    # Without faults the loop is exactly the controller's one-process closed loop of the
    # same command (FaultLoop's default: 10 kN from 10 ms) ...
    command = StepScenario("fault-loop", "10 kN from 0.01 s", 0.7, 0.01, 0.01, level_n=10_000.0)
    reference = run_closed_loop(command, make_controller(DEFAULT_SIM_CONTROLLER))
    assert np.array_equal(nominal.ecu_voltage_raw, reference.voltage_raw[: len(nominal.ecu_voltage_raw)])
    assert np.array_equal(nominal.clamp_force_n, reference.clamp_force_n[: len(nominal.clamp_force_n)])
    # ... which holds the request within the 2 % settling band from 0.3 s on and, with
    # the default controller's integral, within 10 N over the last 100 ms
    assert np.max(np.abs(nominal.clamp_force_n[300:] - 10_000)) < SETTLING_BAND * 10_000
    assert abs(np.mean(nominal.clamp_force_n[-100:]) - 10_000) < 10.0
    assert (nominal.corner_driver_status[10:] == DriverStatus.ACTIVE).all()


def held_on_the_estimate(tr, start: int, within_n: float) -> bool:  # noqa: ANN001
    """From ``start`` on: DEGRADED on the estimate, driving, the true force within
    ``within_n`` of the 10 kN request."""
    return bool((tr.ecu_state[start:] == EcuState.DEGRADED).all()
                and (tr.ecu_drive_enable[start:] == 1).all()
                and np.max(np.abs(tr.clamp_force_n[start:] - 10_000)) <= within_n)


def test_force_sensor_silent_gives_degraded_braking_on_the_estimate_within_the_timeout(nominal) -> None:  # noqa: ANN001
    r, tr = react("drop@CORNER_ClampForce:start=400", nominal)
    assert r.detect_cycles == 0
    assert r.degraded_cycles == FORCE_TIMEOUT - 1 and r.reaction_cycles is None
    assert held_on_the_estimate(tr, 400 + r.degraded_cycles, within_n=100.0)
    reported = [k for k, st in tr.status_frames if k >= 400 and st["Status_ForceEstimated"]]
    assert reported and reported[0] - 400 <= r.degraded_cycles + STATUS_EVERY
    assert r.final_state == "DEGRADED"


@pytest.mark.parametrize("count", [1, FORCE_TIMEOUT - 1])
def test_losses_shorter_than_the_timeout_are_tolerated(nominal, count: int) -> None:  # noqa: ANN001
    r, tr = react(f"drop@CORNER_ClampForce:start=400,count={count}", nominal)
    assert r.detect_cycles == 0 and r.reaction_cycles is None
    assert (tr.ecu_state[400:] == EcuState.ACTIVE).all()


def test_a_burst_of_losses_keeps_the_estimate_for_the_rest_of_the_application(nominal) -> None:  # noqa: ANN001
    # a sensor that came back is not trusted again before the request is withdrawn
    r, tr = react("drop@CORNER_ClampForce:start=400,count=5", nominal)
    assert r.degraded_cycles == FORCE_TIMEOUT - 1 and r.reaction_cycles is None
    assert r.recovered_cycles is None
    assert held_on_the_estimate(tr, 400 + r.degraded_cycles, within_n=100.0)


@pytest.mark.parametrize(
    "spec",
    [
        "seed=2; flip@CORNER_ClampForce:start=400",
        "seed=3; flip@CORNER_ClampForce:start=400,bits=3",
        "counter@CORNER_ClampForce:start=400,mode=freeze",
        "counter@CORNER_ClampForce:start=400,mode=repeat",
        "counter@CORNER_ClampForce:start=400,mode=skip,by=5",
    ],
)
def test_corrupted_or_stale_force_frames_are_rejected_and_give_the_estimate(nominal, spec: str) -> None:  # noqa: ANN001
    r, tr = react(spec, nominal)
    assert r.e2e_errors >= 299  # every affected frame flagged by the E2E check
    assert r.degraded_cycles is not None and r.degraded_cycles <= FORCE_TIMEOUT
    assert r.reaction_cycles is None and r.belief_error_cycles == 0
    assert held_on_the_estimate(tr, 400 + r.degraded_cycles, within_n=100.0)


def test_single_corrupted_frame_is_flagged_in_the_next_status_frame(nominal) -> None:  # noqa: ANN001
    r, tr = react("flip@CORNER_ClampForce:start=400,count=1", nominal)
    assert r.e2e_errors == 1 and r.reaction_cycles is None
    flagged = [k for k, s in tr.status_frames if s["Status_FltForceE2E"]]
    assert flagged == [400]  # cycle 400 sends a status frame after its COM receive


def test_voltage_command_loss_trips_the_corner_watchdog(nominal) -> None:  # noqa: ANN001
    for spec in ("drop@ECU_VoltageCmd:start=400", "seed=6; flip@ECU_VoltageCmd:start=400"):
        r, tr = react(spec, nominal)
        assert r.reaction_cycles == CORNER.watchdog_cycles - 1, spec
        k = 400 + r.reaction_cycles
        assert (tr.corner_voltage_raw[k:] == 0).all()
        assert (tr.corner_driver_status[k:] == DriverStatus.WATCHDOG).all()
        assert r.reported_cycles is not None  # the ECU reports the watchdog flag
        # and the ECU knows it has lost its actuator: FAULT after the corner's
        # WATCHDOG came in `driver_watchdog_fault_frames` MotorState frames in a row
        fault_at = int(np.flatnonzero(tr.ecu_state[400:] == EcuState.FAULT)[0])
        assert fault_at == 10 * ECU.driver_watchdog_fault_frames, spec
        assert (tr.ecu_state[400 + fault_at :] == EcuState.FAULT).all()


def test_motor_state_and_request_timeouts_count_from_the_last_valid_frame(nominal) -> None:  # noqa: ANN001
    r, _ = react("drop@CORNER_MotorState:start=40", nominal)
    assert r.reaction_cycles == ECU.motor_state_timeout_cycles - 10  # last valid frame at 390
    r, tr = react("drop@VCU_BrakeRequest:start=40", nominal)
    assert r.reaction_cycles is None and r.degraded_cycles == ECU.request_timeout_cycles - 10
    k = 400 + r.degraded_cycles
    hold_end = k + ECU.degraded_hold_cycles
    assert (tr.ecu_state[k:] == EcuState.DEGRADED).all()
    assert tr.clamp_force_n[hold_end - 1] > 9_000  # request held
    assert tr.clamp_force_n[-1] < tr.clamp_force_n[hold_end - 1]  # then released


def test_a_sensor_stuck_far_from_the_force_is_caught_by_the_gradient_check(nominal) -> None:  # noqa: ANN001
    """Stuck at 5 kN while 10 kN is applied: a 5 kN step in one cycle is more than the
    brake can do (EcuConfig.force_gradient_max_n_per_cycle): the sample is not used, the
    channel times out -> the ECU brakes on the estimate and holds 10 kN. (The gradient
    bound grows with the cycles, so the stuck value is accepted as the last sensor
    reading from +3: the ECU no longer uses it, belief_error counts that reading.)"""
    r, tr = react("stuck@CORNER_ClampForce:start=400,value=5000", nominal)
    assert r.e2e_errors == 0  # E2E cannot see it: the frames are well-formed
    assert r.degraded_cycles == FORCE_TIMEOUT - 1 and r.final_state == "DEGRADED"
    assert held_on_the_estimate(tr, 400 + r.degraded_cycles, within_n=100.0)


@pytest.mark.parametrize("value", [9_000, 11_000])
def test_a_sensor_stuck_near_the_force_is_caught_by_the_stiffness_check(nominal, value: int) -> None:  # noqa: ANN001
    """Stuck 1 kN off: plausible as a step, but the spindle position (MotorState, every
    10 cycles) says otherwise once the brake moves: FAULT after two failed checks, not
    the estimate (force and spindle disagree: either may be the wrong one)."""
    r, tr = react(f"stuck@CORNER_ClampForce:start=400,value={value}", nominal)
    assert r.e2e_errors == 0
    assert r.reaction_cycles is not None and r.reaction_cycles <= 2 * 10 * 2
    assert r.final_state == "FAULT" and r.degraded_cycles is None
    k = 400 + r.reaction_cycles
    assert (tr.ecu_voltage_raw[k:] == 0).all() and (tr.ecu_drive_enable[k:] == 0).all()


def test_a_delayed_motor_state_never_runs_the_brake_over_the_request(nominal) -> None:  # noqa: ANN001
    """Found by the random campaign: MotorState 11.7 ms late fails the stiffness check
    against a healthy sensor; braking on those stale spindle positions ran the force to
    40 kN. A stiffness failure is FAULT, and an estimate over the request ends it."""
    r, tr = react("delay@CORNER_MotorState:start=3,ms=11.7", nominal)
    margin = ECU.stiffness_tolerance_n + (10_000 >> ECU.stiffness_tolerance_rel_log2)
    assert np.max(tr.clamp_force_n) <= 10_000 + margin
    assert not (tr.ecu_state == EcuState.DEGRADED).any()


def test_a_babbler_on_the_force_id_never_feeds_the_controller(nominal) -> None:  # noqa: ANN001
    """Random frames on CORNER_ClampForce beside the real ones: the receive-rate check
    uses no frame of an over-full cycle, so the channel times out (braking on the
    estimate) instead of passing the ~1/500 random frames that pass CRC and counter."""
    spec = "seed=5; babble@CORNER_ClampForce:start=400,id=0x0B0,n=3,dlc=4,max=30000,s=100"
    r, tr = react(spec, nominal)
    assert r.degraded_cycles is not None and r.degraded_cycles <= FORCE_TIMEOUT
    assert r.belief_error_cycles == 0 and r.final_state == "DEGRADED"
    assert held_on_the_estimate(tr, 400 + r.degraded_cycles, within_n=100.0)


def test_unrelated_frames_at_five_times_the_bus_load_change_nothing(nominal) -> None:  # noqa: ANN001
    spec = "seed=7; babble@CORNER_ClampForce:id=0x7F0,n=9,dlc=8,max=100000,s=10"
    r, tr = react(spec, nominal)
    assert r.frames_affected == 9 * 700
    assert np.array_equal(tr.ecu_voltage_raw, nominal.ecu_voltage_raw)  # lockstep kept
    assert tr.ecu_frames_rx == nominal.ecu_frames_rx + 9 * 700  # all drained each cycle


def test_same_spec_and_seed_give_identical_runs(nominal) -> None:  # noqa: ANN001
    spec = "seed=11; drop@CORNER_ClampForce:start=300,p=0.3; delay@ECU_VoltageCmd:start=300,jitter=2"
    _, a = react(spec, nominal)
    _, b = react(spec, nominal)
    assert np.array_equal(a.ecu_voltage_raw, b.ecu_voltage_raw)
    assert np.array_equal(a.clamp_force_n, b.clamp_force_n)
    _, c = react(spec.replace("seed=11", "seed=12"), nominal)
    assert not np.array_equal(a.ecu_voltage_raw, c.ecu_voltage_raw)


def test_every_report_experiment_runs_and_names_one_frame(nominal) -> None:  # noqa: ANN001
    for exp in EXPERIMENTS:
        r, _ = react(exp.spec, nominal)
        assert r.frames_affected > 0, exp.name
