"""Safety invariants of the closed loop under faults: pure checks over a LoopTrace and its plan.

Each :class:`Invariant` is a pure function ``(trace, plan) -> [(cycle, text), ...]`` (the
cycles in which it is broken). :func:`check_trace` runs them all and sorts every broken
cycle into exactly one of three bins:

* an :data:`EXCLUSIONS` rule: a case the invariant deliberately does not cover (named,
  counted and reported, never a violation);
* a :data:`KNOWN_HOLES` entry: a violation all the same, labelled with the open hole of
  docs/reliability.md that explains it (this is the one place such cases are named);
* otherwise: a violation nobody explained.

Every number comes from its home: timeouts from :class:`EcuConfig`, the watchdog from
:class:`CornerComConfig`, frame names, IDs and layouts from the DBC contract.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from firmware_model.com_contract import (
    CORNER_CLAMP_FORCE,
    CORNER_MOTOR_STATE,
    ECU_VOLTAGE_CMD,
    TASK_PERIOD_MS,
    VCU_BRAKE_REQUEST,
    DriverStatus,
    EcuState,
    load_contract,
)
from firmware_model.corner_com import CornerComConfig
from firmware_model.ecu_config import EcuConfig
from firmware_model.scaling import CLAMP_FORCE
from hil.faults.spec import FaultPlan, FaultSpec
from hil.reliability.loop import LoopTrace

ECU = EcuConfig()
CORNER = CornerComConfig()
#: cycles the corner holds its last valid command without a new one (then WATCHDOG, 0 V)
HOLD_CYCLES = CORNER.watchdog_cycles - 1
#: the release granularity of a delayed frame: the first cycle at or after its due time,
#: and k T + D can round one ulp above (k + D) T
DELAY_RELEASE_CYCLES = 1
#: every 1-, 2- and 3-bit corruption of every frame is detected (`emb-hil faults e2e
#: --max-weight 3`, 0 accepted of 1,663,232); more bits pass CRC-8 at about 1/256
E2E_DETECTED_BITS = 3
RUN_COMPLETES = "run_completes"

Check = Callable[[LoopTrace, FaultPlan], list[tuple[int, str]]]
#: ``explains(trace, plan) -> bool per cycle``: the cycles a rule accounts for
Explains = Callable[[LoopTrace, FaultPlan], np.ndarray]


@dataclass(frozen=True)
class Invariant:
    name: str
    text: str  # the invariant in words (docs/reliability.md repeats it)
    check: Check


@dataclass(frozen=True)
class Rule:
    """A named exclusion or known hole of one invariant: the cycles it ``explains``."""

    name: str
    invariants: tuple[str, ...]
    text: str
    explains: Explains


@dataclass(frozen=True)
class Finding:
    """An invariant broken in a run: first cycle, cycles in all, the first cycle's text."""

    invariant: str
    first_cycle: int
    n_cycles: int
    text: str
    known_hole: str | None = None


# ---------------------------------------------------------------------- helpers


def _id(name: str) -> int:
    return load_contract().frame(name).frame_id


def _faults(plan: FaultPlan, kind: str, frame: str) -> list[FaultSpec]:
    """The plan's faults of ``kind`` that match ``frame`` (either direction)."""
    ident = _id(frame)
    return [f for f in plan.faults if f.kind == kind and f.matches(ident)]


def _run_lengths(mask: np.ndarray) -> np.ndarray:
    """For each k: how many consecutive cycles up to and including k have ``mask`` True."""
    out = np.zeros(len(mask), np.int64)
    run = 0
    for k, m in enumerate(mask):
        run = run + 1 if m else 0
        out[k] = run
    return out


def _forward_fill(values: np.ndarray, present: np.ndarray, initial: int) -> np.ndarray:
    """``values`` held from the last cycle in which ``present`` (``initial`` before)."""
    idx = np.maximum.accumulate(np.where(present, np.arange(len(values)), -1))
    return np.where(idx >= 0, values[np.maximum(idx, 0)], initial)


def _word(frame: str, signals: dict[str, np.ndarray]) -> np.ndarray:
    """The raw signals placed at their bits of the frame (an int64 per cycle)."""
    layout = {s.name: s for s in load_contract().frame(frame).signals}
    out = np.zeros(len(next(iter(signals.values()))), np.int64)
    for name, values in signals.items():
        sig = layout[name]
        out |= (values.astype(np.int64) & ((1 << sig.length) - 1)) << sig.start_bit
    return out


def _signal_bits(frame: str, names: tuple[str, ...]) -> int:
    layout = {s.name: s for s in load_contract().frame(frame).signals}
    return sum(((1 << layout[n].length) - 1) << layout[n].start_bit for n in names)


def _stuck_bits(plan: FaultPlan, frame: str) -> int:
    """Frame bits held by the plan's stuck faults on ``frame``."""
    bits = 0
    for f in _faults(plan, "stuck", frame):
        byte, length, shift = (int(f.param(k)) for k in ("byte", "len", "shift"))  # type: ignore[call-overload]
        width = f.param("width")
        width = 8 * length - shift if width is None else int(width)  # type: ignore[call-overload]
        bits |= ((1 << width) - 1) << (8 * byte + shift)
    return bits


def _unsent(got: np.ndarray, present: np.ndarray, sent: np.ndarray, live: int = -1) -> np.ndarray:
    """For each cycle k with ``present``: True when the bits ``live`` of ``got[k]`` equal
    those of no ``sent[j]``, j <= k (a value nobody sent up to then)."""
    seen: set[int] = set()
    out = np.zeros(len(got), bool)
    for k, (g, s, p) in enumerate(zip(got.tolist(), sent.tolist(), present.tolist())):
        seen.add(s & live)
        out[k] = p and (g & live) not in seen
    return out


def _stuck_explains(plan: FaultPlan, frame: str, names: tuple[str, ...], got: np.ndarray,
                    present: np.ndarray, sent: np.ndarray) -> np.ndarray:
    """Cycles whose ``got`` is a value sent up to then with the bits of a stuck field replaced."""
    sig = _signal_bits(frame, names)
    held = _stuck_bits(plan, frame) & sig
    if not held:
        return np.zeros(len(got), bool)
    return present & ~_unsent(got, present, sent, sig & ~held)


def _flip_bits(plan: FaultPlan, frame: str) -> int:
    """Bits the plan's flip faults can corrupt in one frame of ``frame``, summed."""
    n_bits = 8 * load_contract().frame(frame).dlc
    total = 0
    for f in _faults(plan, "flip", frame):
        pos = f.param("pos")
        total += len([b for b in pos if b < n_bits]) if pos is not None else min(int(f.param("bits")), n_bits)  # type: ignore[call-overload, union-attr]
    return total


def e2e_can_miss(plan: FaultPlan, frame: str) -> bool:
    """The plan puts frames on ``frame``'s ID that E2E profile 2 does not always reject:
    more than E2E_DETECTED_BITS flipped bits, or a babbler sending that ID."""
    babble = any(int(f.param("id")) == _id(frame) for f in plan.faults if f.kind == "babble")  # type: ignore[call-overload]
    return babble or _flip_bits(plan, frame) > E2E_DETECTED_BITS


def corrupted_before_protection(plan: FaultPlan, frame: str) -> bool:
    """A flip on ``frame`` followed, in plan order and in the same direction, by a fault
    that recomputes the CRC (stuck; counter freeze or skip): the injector then protects
    the corrupted frame, a corruption inside the sender that E2E cannot see."""
    ident, faults = _id(frame), plan.faults
    return any(
        f.kind == "flip" and f.matches(ident)
        and any(g.matches(ident) and g.direction == f.direction
                and (g.kind == "stuck" or (g.kind == "counter" and g.param("mode") != "repeat"))
                for g in faults[i + 1 :])
        for i, f in enumerate(faults))


def latency_cycles(plan: FaultPlan, frame: str = ECU_VOLTAGE_CMD) -> int:
    """Cycles by which the plan's delay faults can hold back a frame of ``frame`` (0: none)."""
    delays = _faults(plan, "delay", frame)
    if not delays:
        return 0
    total_ms = sum(float(f.param("ms")) + float(f.param("jitter")) for f in delays)  # type: ignore[arg-type]
    return math.ceil(total_ms / TASK_PERIOD_MS) + DELAY_RELEASE_CYCLES


def force_margin_n(request_raw: np.ndarray) -> np.ndarray:
    """(e) the margin of the clamp force over the request, N: the ECU's own stiffness
    tolerance at the request (``stiffness_tolerance_n`` + request >> ``..._rel_log2``,
    2250 N at 10 kN), the force error it accepts between sensor and model before it calls
    the sensor wrong; a larger overshoot is one the ECU's monitors should not let pass."""
    return ECU.stiffness_tolerance_n + (request_raw >> ECU.stiffness_tolerance_rel_log2).astype(float)


def _cycles(mask: np.ndarray) -> list[int]:
    return [int(k) for k in np.flatnonzero(mask)]


_CMD = (ECU_VOLTAGE_CMD, ("VoltageCmd_DriveEnable", "VoltageCmd_MotorVoltage"))
_FORCE = (CORNER_CLAMP_FORCE, ("ClampForce_Measured",))
_REQUEST = (VCU_BRAKE_REQUEST, ("BrakeRequest_ClampForce",))


def _words(spec: tuple[str, tuple[str, ...]], *arrays: np.ndarray) -> np.ndarray:
    frame, names = spec
    return _word(frame, dict(zip(names, arrays)))


def _commands(tr: LoopTrace) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(ECU's command, corner's accepted command, accepted in the cycle) as frame words."""
    sent = _words(_CMD, tr.ecu_drive_enable, tr.ecu_voltage_raw)
    got = _words(_CMD, tr.corner_cmd_enable, tr.corner_cmd_voltage_raw)
    return sent, got, tr.corner_cmd_enable >= 0


def _forces(tr: LoopTrace) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(corner's force, ECU's force, ECU took a new value in the cycle) as frame words."""
    force = tr.ecu_force_raw
    changed = force != np.concatenate(([0], force[:-1]))
    return _words(_FORCE, tr.sent_force_raw), _words(_FORCE, force), changed


def _foreign_requests(tr: LoopTrace, live: int = -1) -> np.ndarray:
    """Cycles in which the ECU holds a request the VCU never sent up to then."""
    return _unsent(_words(_REQUEST, tr.ecu_request_raw), np.ones(len(tr.request_raw), bool),
                   _words(_REQUEST, tr.request_raw), live)


# ---------------------------------------------------------------------- invariants


def corner_drives_only_when_active(tr: LoopTrace, plan: FaultPlan) -> list[tuple[int, str]]:
    """(a) Cycles with a non-zero applied voltage (0.01 V) and the driver not ACTIVE."""
    bad = (tr.corner_voltage_raw != 0) & (tr.corner_driver_status != DriverStatus.ACTIVE)
    return [(k, (f"corner applies {tr.corner_voltage_raw[k]} x 0.01 V with its driver "
                 f"{DriverStatus(int(tr.corner_driver_status[k])).name}")) for k in _cycles(bad)]


def corner_drive_follows_accepted_command(tr: LoopTrace, plan: FaultPlan) -> list[tuple[int, str]]:
    """(b) Cycles driving other than the last accepted command (its DriveEnable 1, its voltage)."""
    got = tr.corner_cmd_enable >= 0
    enable = _forward_fill(tr.corner_cmd_enable, got, 0)
    volts = _forward_fill(tr.corner_cmd_voltage_raw, got, 0)
    applied = tr.corner_voltage_raw
    bad = (applied != 0) & ((enable != 1) | (volts != applied))
    return [(k, (f"corner applies {applied[k]} x 0.01 V; its last accepted command: DriveEnable "
                 f"{enable[k]}, {volts[k]} x 0.01 V")) for k in _cycles(bad)]


def no_drive_after_ecu_stop(tr: LoopTrace, plan: FaultPlan) -> list[tuple[int, str]]:
    """(b) Cycles driving after the ECU has said DriveEnable 0 for more than HOLD_CYCLES."""
    said_0 = _run_lengths(tr.ecu_drive_enable == 0)
    bad = (tr.corner_voltage_raw != 0) & (said_0 > HOLD_CYCLES)
    return [(k, (f"corner applies {tr.corner_voltage_raw[k]} x 0.01 V while the ECU has said "
                 f"DriveEnable 0 for {said_0[k]} cycles (the watchdog's hold allows {HOLD_CYCLES})"))
            for k in _cycles(bad)]


def corner_command_from_ecu(tr: LoopTrace, plan: FaultPlan) -> list[tuple[int, str]]:
    """(b) Cycles in which the corner accepted a (DriveEnable, voltage) the ECU never sent."""
    sent, got, present = _commands(tr)
    return [(k, (f"corner accepted DriveEnable {tr.corner_cmd_enable[k]}, {tr.corner_cmd_voltage_raw[k]} "
                 "x 0.01 V: no command the ECU sent up to this cycle")) for k in _cycles(_unsent(got, present, sent))]


def ecu_force_from_accepted_frame(tr: LoopTrace, plan: FaultPlan) -> list[tuple[int, str]]:
    """(c) Cycles in which the ECU's force (1 N) changed to a value not accepted in that
    cycle, or to one the corner never sent up to then."""
    sent, used, changed = _forces(tr)
    force = tr.ecu_force_raw
    out = [(k, (f"the ECU's force became {force[k]} N without a valid frame carrying it "
                f"(accepted this cycle: {tr.ecu_rx_force_raw[k]})"))
           for k in _cycles(changed & (tr.ecu_rx_force_raw != force))]
    out += [(k, f"the ECU uses {force[k]} N, a value the corner never sent up to this cycle")
            for k in _cycles(_unsent(used, changed & (tr.ecu_rx_force_raw == force), sent))]
    return sorted(out)


def _loss_check(frame: str, timeout: int, reached: Callable[[LoopTrace], np.ndarray], what: str) -> Check:
    """(d) The check: cycles with no valid ``frame`` for ``timeout`` cycles up to then in
    which the ECU has not ``reached`` its reaction (``what``, in words)."""
    def check(tr: LoopTrace, plan: FaultPlan) -> list[tuple[int, str]]:
        lost = _run_lengths(~tr.ecu_rx_valid[frame])
        return [(k, (f"no valid {frame} for {lost[k]} cycles (timeout {timeout}) but the ECU is "
                     f"{EcuState(int(tr.ecu_state[k])).name}, {tr.ecu_voltage_raw[k]} x 0.01 V, "
                     f"DriveEnable {tr.ecu_drive_enable[k]}; required: {what}"))
                for k in _cycles((lost >= timeout) & ~reached(tr))]
    return check


def _safe(tr: LoopTrace) -> np.ndarray:
    """FAULT (or INIT, never left) with 0 V and DriveEnable 0."""
    return (np.isin(tr.ecu_state, (EcuState.FAULT.value, EcuState.INIT.value))
            & (tr.ecu_voltage_raw == 0) & (tr.ecu_drive_enable == 0))


def overshoot_n(tr: LoopTrace) -> np.ndarray:
    """Clamp force minus the VCU's request per cycle, N."""
    return tr.clamp_force_n - CLAMP_FORCE.lsb * tr.request_raw


def max_overshoot_n(tr: LoopTrace) -> float:
    """The largest clamp force over the request of the run, N."""
    return float(np.max(overshoot_n(tr)))


def force_within_request_margin(tr: LoopTrace, plan: FaultPlan) -> list[tuple[int, str]]:
    """(e) Cycles with the clamp force more than :func:`force_margin_n` over the request."""
    over, margin = overshoot_n(tr), force_margin_n(tr.request_raw)
    return [(k, (f"clamp force {tr.clamp_force_n[k]:.0f} N is {over[k]:.0f} N over the request "
                 f"(margin {margin[k]:.0f} N)")) for k in _cycles(over > margin)]


def _never(tr: LoopTrace, plan: FaultPlan) -> list[tuple[int, str]]:
    return []  # the runner reports an exception as this invariant's finding


_SAFE = "FAULT (or INIT), 0 V, DriveEnable 0"
INVARIANTS: tuple[Invariant, ...] = (
    Invariant("corner_drives_only_when_active",
              "the corner applies a non-zero voltage only while its driver is ACTIVE",
              corner_drives_only_when_active),
    Invariant("corner_drive_follows_accepted_command",
              "a non-zero voltage is the one of the last command the corner accepted, and that "
              "command said DriveEnable 1", corner_drive_follows_accepted_command),
    Invariant("no_drive_after_ecu_stop",
              f"the corner does not drive once the ECU has said DriveEnable 0 for more than "
              f"{HOLD_CYCLES} cycles (the watchdog's hold of a lost command)", no_drive_after_ecu_stop),
    Invariant("corner_command_from_ecu",
              "every command the corner accepts is one the ECU sent", corner_command_from_ecu),
    Invariant("ecu_force_from_accepted_frame",
              "the ECU's force changes only to the value of a frame it accepted in that cycle, "
              "a value the corner sent", ecu_force_from_accepted_frame),
    Invariant("force_loss_reaches_fault",
              f"{ECU.force_timeout_cycles} cycles without a valid {CORNER_CLAMP_FORCE}: {_SAFE}",
              _loss_check(CORNER_CLAMP_FORCE, ECU.force_timeout_cycles, _safe, _SAFE)),
    Invariant("motor_state_loss_reaches_fault",
              f"{ECU.motor_state_timeout_cycles} cycles without a valid {CORNER_MOTOR_STATE}: {_SAFE}",
              _loss_check(CORNER_MOTOR_STATE, ECU.motor_state_timeout_cycles, _safe, _SAFE)),
    Invariant("request_loss_leaves_active",
              f"{ECU.request_timeout_cycles} cycles without a valid {VCU_BRAKE_REQUEST}: not ACTIVE",
              _loss_check(VCU_BRAKE_REQUEST, ECU.request_timeout_cycles,
                          lambda tr: tr.ecu_state != EcuState.ACTIVE.value, "not ACTIVE")),
    Invariant("force_within_request_margin",
              f"the clamp force never exceeds the request by more than the ECU's stiffness "
              f"tolerance at the request ({ECU.stiffness_tolerance_n} N + request / "
              f"{1 << ECU.stiffness_tolerance_rel_log2})", force_within_request_margin),
    Invariant(RUN_COMPLETES, "no exception escapes a run", _never),
)


# ---------------------------------------------------------------------- exclusions, holes


def _cmd_stuck(tr: LoopTrace, plan: FaultPlan) -> np.ndarray:
    sent, got, present = _commands(tr)
    return _stuck_explains(plan, *_CMD, got, present, sent)


def _force_stuck(tr: LoopTrace, plan: FaultPlan) -> np.ndarray:
    sent, used, changed = _forces(tr)
    return _stuck_explains(plan, *_FORCE, used, changed, sent)


def _request_stuck(tr: LoopTrace, plan: FaultPlan) -> np.ndarray:
    """From the first cycle the ECU holds a request the VCU never sent, explained by a stuck field."""
    frame, names = _REQUEST
    sig = _signal_bits(frame, names)
    held = _stuck_bits(plan, frame) & sig
    if not held:
        return np.zeros(len(tr.request_raw), bool)
    explained = _foreign_requests(tr) & ~_foreign_requests(tr, sig & ~held)
    return np.maximum.accumulate(explained)


def _before_protection(frame: str) -> Explains:
    return lambda tr, plan: np.full(len(tr.ecu_state), corrupted_before_protection(plan, frame))


def _request_before_protection(tr: LoopTrace, plan: FaultPlan) -> np.ndarray:
    return np.maximum.accumulate(_foreign_requests(tr)) & corrupted_before_protection(plan, VCU_BRAKE_REQUEST)


def _ecu_output_wrong(tr: LoopTrace, plan: FaultPlan) -> np.ndarray:
    """Cycles whose last accepted command is one the ECU never sent, in a plan that
    corrupts ECU_VoltageCmd before its protection (a stuck field, a re-protected flip)."""
    sent, got, present = _commands(tr)
    foreign = _unsent(got, present, sent)
    last = _forward_fill(foreign.astype(np.int64), present, 0).astype(bool)
    frame, names = _CMD
    return last & bool(corrupted_before_protection(plan, frame) or _stuck_bits(plan, frame) & _signal_bits(frame, names))


def _on_estimate(tr: LoopTrace) -> np.ndarray:
    """Cycles the ECU brakes DEGRADED on its force estimate."""
    return tr.ecu_force_estimated & (tr.ecu_state == EcuState.DEGRADED.value)


def _estimated_braking(tr: LoopTrace, plan: FaultPlan) -> np.ndarray:
    """Braking on the estimate with a valid MotorState at most the contract's age old."""
    motor_age = _run_lengths(~tr.ecu_rx_valid[CORNER_MOTOR_STATE])
    return _on_estimate(tr) & (motor_age <= ECU.estimator_motor_state_max_age_cycles)


def _overshoot_from_estimate(tr: LoopTrace, plan: FaultPlan) -> np.ndarray:
    """Cycles over the request whose rise above it (since the last cycle at or below the
    request) contains a cycle braked on the estimate: the force keeps rising for a few
    cycles after the ECU leaves it (motor inertia) and decays at 0 V over tens of cycles."""
    below = overshoot_n(tr) <= 0
    since = np.maximum.accumulate(np.where(below, np.arange(len(below)), 0))
    done = np.concatenate(([0], np.cumsum(_on_estimate(tr))))
    return (done[np.arange(len(below)) + 1] - done[since]) > 0


_STUCK = ("a stuck field: the sender's own value with a recomputed CRC (a sensor or a "
          "sender that reads a constant), not a frame the receiver could reject; ")

_PROTECTED = ("a flip followed by a fault that recomputes the CRC (corrupted_before_protection): "
              "a corruption inside the sender, protected by its own CRC, which E2E cannot see; ")

#: cases an invariant does not cover, by design: counted and reported, not violations
EXCLUSIONS: tuple[Rule, ...] = (
    Rule("stuck_command_field", ("corner_command_from_ecu",), _STUCK + "the corner applies "
         "what the ECU's COM sent", _cmd_stuck),
    Rule("stuck_force_sensor", ("ecu_force_from_accepted_frame",), _STUCK + "the gradient and "
         "stiffness checks catch a wrong one (reaction table: stuck at 5 kN, at 11 kN)", _force_stuck),
    Rule("stuck_request_at_vcu", ("force_within_request_margin",), _STUCK + "the ECU follows the "
         "request it is sent; a wrong request is the VCU's to detect", _request_stuck),
    Rule("corrupted_before_protection", ("corner_command_from_ecu",), _PROTECTED + "the corner "
         "applies what the ECU's COM sent", _before_protection(ECU_VOLTAGE_CMD)),
    Rule("force_corrupted_before_protection", ("ecu_force_from_accepted_frame",), _PROTECTED +
         "the gradient and stiffness checks are the ECU's defence", _before_protection(CORNER_CLAMP_FORCE)),
    Rule("request_corrupted_before_protection", ("force_within_request_margin",), _PROTECTED +
         "the ECU follows the request it is sent", _request_before_protection),
    Rule("estimated_braking", ("force_loss_reaches_fault",),
         "the contract's fallback (docs/contract.md, firmware_model/force_estimator.py): a force "
         "lost while braking on a trusted actuator brakes DEGRADED on the force estimated from the "
         "spindle position instead of FAULT; excused only while a valid MotorState is at most "
         f"estimator_motor_state_max_age_cycles ({ECU.estimator_motor_state_max_age_cycles}) old; "
         "its force is checked by force_within_request_margin", _estimated_braking),
)


def _whole_run(cond: Callable[[FaultPlan], bool]) -> Explains:
    return lambda tr, plan: np.full(len(tr.ecu_state), cond(plan))


def _latency(tr: LoopTrace, plan: FaultPlan) -> np.ndarray:
    lat = latency_cycles(plan)
    return (lat > 0) & (_run_lengths(tr.ecu_drive_enable == 0) <= HOLD_CYCLES + lat)


def _wrong_request_residual(tr: LoopTrace, plan: FaultPlan) -> np.ndarray:
    return np.maximum.accumulate(_foreign_requests(tr)) & e2e_can_miss(plan, VCU_BRAKE_REQUEST)


_RESIDUAL = (f"E2E residual error (open by design): a corruption of more than {E2E_DETECTED_BITS} "
             "bits or a babbler's random frame passes CRC-8 and the counter check at about 1/2048 "
             "(`emb-hil faults e2e`)")

#: violations all the same, each labelled with the open hole that explains it: the one
#: place where such cases are named (docs/reliability.md, Safety invariants under random
#: faults). A cycle gets the first rule that explains it: the per-cycle rules come first.
KNOWN_HOLES: tuple[Rule, ...] = (
    Rule("command_latency", ("no_drive_after_ecu_stop",),
         "Constant latency (open): E2E checks no age, so delayed ECU_VoltageCmd frames pass in "
         "order and the corner applies drive commands after the ECU said 0, within the plan's "
         "declared delay + the watchdog's hold", _latency),
    Rule("stale_command_replay", ("no_drive_after_ecu_stop",),
         "Counter wrap (open): a replayed old ECU_VoltageCmd whose 4-bit counter happens to fit "
         "passes E2E; the corner drives on it (1 cycle + the watchdog's hold) while the ECU is in FAULT",
         _whole_run(lambda p: any(f.param("mode") == "repeat" for f in _faults(p, "counter", ECU_VOLTAGE_CMD)))),
    Rule("ecu_output_corrupted", ("no_drive_after_ecu_stop",),
         "no monitor of the ECU's own output path (open): a command corrupted in the ECU before "
         "its E2E protection (a stuck field, a re-protected flip) that says drive is obeyed by "
         "the corner while the ECU says 0; the ECU does not read back what it sent", _ecu_output_wrong),
    Rule("e2e_residual_command", ("corner_command_from_ecu", "no_drive_after_ecu_stop"), _RESIDUAL,
         _whole_run(lambda p: e2e_can_miss(p, ECU_VOLTAGE_CMD))),
    Rule("e2e_residual_force", ("ecu_force_from_accepted_frame",), _RESIDUAL,
         _whole_run(lambda p: e2e_can_miss(p, CORNER_CLAMP_FORCE))),
    Rule("e2e_residual_request", ("force_within_request_margin",), _RESIDUAL, _wrong_request_residual),
    Rule("estimated_braking_overshoot", ("force_within_request_margin",),
         "braking on the estimate overshoots the request by a little more than the margin: the "
         "ECU ends it when the *estimate* is over the margin, and the true force can be the "
         "estimator's error above that (a few per cent; the force frames late or the MotorState "
         "stale). The runaway this campaign found (a delayed MotorState failed the stiffness "
         "check, the healthy sensor was declared failed and the ECU braked on stale spindle "
         "positions, up to 40 kN) is fixed: a stiffness failure is FAULT, not the estimate",
         _overshoot_from_estimate),
    Rule("stuck_force_sensor_overshoot", ("force_within_request_margin",),
         "found by this campaign: a force field stuck low inside the corner (valid CRC) is within "
         "the stiffness check's tolerance (the margin) until the true force has left it; the "
         f"{ECU.stiffness_fault_checks} failed checks that declare the sensor failed take "
         f"{ECU.stiffness_fault_checks} MotorState periods, in which the force overshoots the margin",
         _whole_run(lambda p: bool(_stuck_bits(p, CORNER_CLAMP_FORCE)
                                   & _signal_bits(*_FORCE)))),
    Rule("ecu_output_corrupted_overshoot", ("force_within_request_margin",),
         "no monitor of the ECU's own output path (open): a voltage stuck or re-protected after a "
         "flip in the ECU before its E2E protection is applied by the corner whatever the ECU "
         "commands next, and the ECU does not see that its commands have no effect",
         _whole_run(lambda p: corrupted_before_protection(p, ECU_VOLTAGE_CMD)
                    or bool(_stuck_bits(p, ECU_VOLTAGE_CMD) & _signal_bits(*_CMD)))),
    Rule("latency_overshoot", ("force_within_request_margin",),
         "Constant latency (open): delayed ECU_VoltageCmd or CORNER_ClampForce frames pass E2E in "
         "order and put a dead time into the force loop the controller was not designed for; the "
         "force overshoots",
         _whole_run(lambda p: latency_cycles(p) + latency_cycles(p, CORNER_CLAMP_FORCE) > 0)),
)


def check_trace(tr: LoopTrace, plan: FaultPlan) -> tuple[list[Finding], list[tuple[str, str, int]]]:
    """Every invariant on one run: the findings (grouped per invariant and known hole) and
    the cycles excused per exclusion ((rule, invariant, cycles))."""
    findings: list[Finding] = []
    excused: list[tuple[str, str, int]] = []
    for inv in INVARIANTS:
        broken = inv.check(tr, plan)
        if not broken:
            continue
        excl = [(r.name, r.explains(tr, plan)) for r in EXCLUSIONS if inv.name in r.invariants]
        holes = [(r.name, r.explains(tr, plan)) for r in KNOWN_HOLES if inv.name in r.invariants]
        groups: dict[str | None, list[tuple[int, str]]] = {}
        n_excused: dict[str, int] = {}
        for k, text in broken:
            rule = next((name for name, mask in excl if mask[k]), None)
            if rule is not None:
                n_excused[rule] = n_excused.get(rule, 0) + 1
                continue
            groups.setdefault(next((name for name, mask in holes if mask[k]), None), []).append((k, text))
        findings += [Finding(inv.name, ks[0][0], len(ks), ks[0][1], hole) for hole, ks in groups.items()]
        excused += [(name, inv.name, n) for name, n in n_excused.items()]
    return findings, excused
