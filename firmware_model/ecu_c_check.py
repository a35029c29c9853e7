"""Bit-exactness of the C ECU against the Python model on generated receive traffic.

A *traffic* generator plays the corner and the VCU: valid, E2E-protected frames from
:class:`firmware_model.com.TxChannel` (clamp force every cycle, MotorState and the
brake request every 10 cycles) whose force follows the stiffness curve at a moving
spindle position, and *episodes* that disturb it for a number of cycles (see
:data:`EPISODE_KINDS`): missing frames, silences long enough for every timeout,
corrupt bytes, wrong DLCs, repeated counters, late frames, babbling IDs, unknown
IDs, out-of-range values, driver status reports, a stuck force sensor, random
payloads, request changes and power-on resets.

:func:`compare_episodes` steps :class:`~firmware_model.ecu.EcuTask` and
:class:`~firmware_model.ecu_c.CEcuTask` with identical inputs and one of the controllers
the C firmware implements (default the table law) and compares, every cycle, the
transmitted frames and the state (:func:`state_differences`, the controller's state
included);
:func:`compare_random` does that for ``cycles`` cycles of seeded random episodes
(the benchmark's 10^6-cycle run; the test suite runs a few thousand).
"""

from __future__ import annotations

import random
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field

from firmware_model.com import TxChannel
from firmware_model.com_contract import (
    CORNER_CLAMP_FORCE,
    CORNER_MOTOR_STATE,
    VCU_BRAKE_REQUEST,
    Contract,
    DriverStatus,
    EcuState,
    load_contract,
)
from firmware_model.ecu import EcuTask, RawController
from firmware_model.ecu_c import ESTIMATOR_FIELDS, CEcuTask, python_controller_state
from firmware_model.ecu_config import EcuConfig
from firmware_model.frames import CanFrame
from firmware_model.controllers import make_ecu_controller
from firmware_model.stiffness_table import StiffnessTable, default_table

#: what an episode does to the traffic for its cycles
EPISODE_KINDS = (
    "normal", "drop_force", "drop_motor", "drop_request", "silence", "corrupt", "wrong_dlc",
    "repeat", "late", "babble", "unknown_id", "out_of_range", "driver_status", "stuck_force",
    "random_payload", "request_change", "shuffle", "reset",
)
INPUT_PERIOD_CYCLES = 10  # MotorState and the brake request (dbc/emb.dbc: 10 ms)
SPINDLE_STEP_MAX_RAW = 10  # spindle movement per cycle, 0.1 um (about 120 N of force)
FORCE_NOISE_RAW = 40  # +- noise of the generated force, 1 N


@dataclass(frozen=True)
class Episode:
    """``kind`` (one of :data:`EPISODE_KINDS`) for ``cycles`` task cycles; ``seed``
    draws its details (probabilities, values, which frame)."""

    kind: str
    cycles: int
    seed: int


class Traffic:
    """The corner and VCU senders: per cycle, the frames that reach the ECU."""

    def __init__(self, contract: Contract, stiffness: StiffnessTable, seed: int) -> None:
        self.contract = contract
        self.stiffness = stiffness
        self.rng = random.Random(seed)
        self.tx = {name: TxChannel(contract.frame(name))
                   for name in (CORNER_CLAMP_FORCE, CORNER_MOTOR_STATE, VCU_BRAKE_REQUEST)}
        self.input_ids = {contract.frame(n).frame_id for n in self.tx}
        self.k = 0
        self.motor_phase = self.rng.randrange(INPUT_PERIOD_CYCLES)
        self.request_phase = self.rng.randrange(INPUT_PERIOD_CYCLES)
        self.spindle_raw = stiffness.origin_raw
        self.spindle_target_raw = stiffness.origin_raw
        self.request_raw = self.rng.randrange(0, 30_000)
        self.driver_status = int(DriverStatus.ACTIVE)
        self.stuck_force_raw: int | None = None
        self.carry: list[CanFrame] = []  # late frames, delivered next cycle
        self.last: list[CanFrame] = []

    # ------------------------------------------------------------------ the senders
    def _force_raw(self) -> int:
        if self.stuck_force_raw is not None:
            return self.stuck_force_raw
        f = self.stiffness.force_raw(self.spindle_raw) + self.rng.randint(-FORCE_NOISE_RAW, FORCE_NOISE_RAW)
        return min(max(f, 0), 50_000)

    def _move(self) -> None:
        if self.rng.random() < 0.01:
            lo, hi = self.stiffness.origin_raw - 200, self.stiffness.end_raw + 200
            self.spindle_target_raw = self.rng.randint(max(lo, -30_000), min(hi, 30_000))
        step = max(-SPINDLE_STEP_MAX_RAW, min(SPINDLE_STEP_MAX_RAW, self.spindle_target_raw - self.spindle_raw))
        self.spindle_raw += step

    def _signals(self, name: str, out_of_range: bool) -> dict[str, int]:
        rng = self.rng
        if name == CORNER_CLAMP_FORCE:
            v = rng.randint(50_001, 65_535) if out_of_range else self._force_raw()
            return {"ClampForce_Measured": v}
        if name == CORNER_MOTOR_STATE:
            raw = {"MotorState_DriverStatus": self.driver_status,
                   "MotorState_Speed": rng.randint(-9_000, 9_000),
                   "MotorState_Current": rng.randint(-9_000, 9_000),
                   "MotorState_SpindlePos": self.spindle_raw}
            if out_of_range:
                which = rng.randrange(4)
                if which == 0:
                    raw["MotorState_DriverStatus"] = rng.randint(5, 15)
                elif which == 1:
                    raw["MotorState_Speed"] = rng.choice((-1, 1)) * rng.randint(10_001, 32_767)
                elif which == 2:
                    raw["MotorState_Current"] = rng.choice((-1, 1)) * rng.randint(10_001, 32_767)
                else:
                    raw["MotorState_SpindlePos"] = rng.choice((-1, 1)) * rng.randint(30_001, 32_767)
            return raw
        v = rng.randint(50_001, 65_535) if out_of_range else self.request_raw
        return {"BrakeRequest_ClampForce": v}

    def _base(self, p_out_of_range: float) -> list[CanFrame]:
        names = [CORNER_CLAMP_FORCE]
        if self.k % INPUT_PERIOD_CYCLES == self.motor_phase:
            names.append(CORNER_MOTOR_STATE)
        if self.k % INPUT_PERIOD_CYCLES == self.request_phase:
            names.append(VCU_BRAKE_REQUEST)
        return [self.tx[n].frame(self._signals(n, self.rng.random() < p_out_of_range)) for n in names]

    def _random_frame(self, frame_id: int, dlc: int) -> CanFrame:
        return CanFrame(frame_id, bytes(self.rng.randrange(256) for _ in range(dlc)))

    # ------------------------------------------------------------------ episodes
    def cycles(self, episode: Episode) -> Iterator[tuple[list[CanFrame], bool]]:
        """The episode's cycles: (frames in arrival order, power-on reset before it)."""
        ep = random.Random(episode.seed)
        p = ep.uniform(0.1, 0.6)
        babble_name = ep.choice(sorted(self.tx))
        kind = episode.kind
        if kind == "driver_status":
            self.driver_status = ep.randint(0, 4)
        elif kind == "stuck_force":
            self.stuck_force_raw = self._force_raw()
            self.spindle_target_raw = ep.randint(-30_000, 30_000)
        elif kind == "request_change":
            self.request_raw = ep.randint(0, 50_000)
        for i in range(episode.cycles):
            self._move()
            frames = self.carry + self._base(p if kind == "out_of_range" else 0.0)
            self.carry = []
            if kind == "drop_force":
                frames = [f for f in frames if f.arbitration_id != self.contract.frame(CORNER_CLAMP_FORCE).frame_id
                          or ep.random() >= p]
            elif kind in ("drop_motor", "drop_request"):
                fid = self.contract.frame(CORNER_MOTOR_STATE if kind == "drop_motor" else VCU_BRAKE_REQUEST).frame_id
                frames = [f for f in frames if f.arbitration_id != fid]
            elif kind == "silence":
                frames = []
            elif kind == "corrupt":
                frames = [self._corrupt(f, ep) if ep.random() < p else f for f in frames]
            elif kind == "wrong_dlc":
                frames = [self._resize(f, ep) if ep.random() < p else f for f in frames]
            elif kind == "repeat":
                frames = frames + [f for f in frames + self.last if ep.random() < p]
            elif kind == "late":
                keep = []
                for f in frames:
                    (self.carry if ep.random() < p else keep).append(f)
                frames = keep
            elif kind == "babble":
                layout = self.contract.frame(babble_name)
                extra = ep.randint(1, 6)
                frames = frames + [self._random_frame(layout.frame_id, layout.dlc) for _ in range(extra)]
            elif kind == "unknown_id":
                for _ in range(ep.randint(1, 4)):
                    fid = ep.randrange(0x800)
                    if fid not in self.input_ids:
                        frames.insert(ep.randrange(len(frames) + 1), self._random_frame(fid, ep.randint(0, 8)))
            elif kind == "random_payload":
                frames = [self._random_frame(f.arbitration_id, len(f.data)) if ep.random() < p else f
                          for f in frames]
            elif kind == "shuffle":
                ep.shuffle(frames)
            self.last = frames
            self.k += 1
            yield frames, kind == "reset" and i == 0
        if kind == "stuck_force":
            self.stuck_force_raw = None
        if kind == "driver_status" and episode.seed % 2 == 0:
            # half of the reports end with the episode, the others persist into the next
            self.driver_status = int(DriverStatus.ACTIVE)

    def _corrupt(self, frame: CanFrame, rng: random.Random) -> CanFrame:
        data = bytearray(frame.data)
        if not data:
            return frame
        i = rng.randrange(len(data))
        data[i] ^= (1 << rng.randrange(8)) if rng.random() < 0.7 else rng.randrange(1, 256)
        return CanFrame(frame.arbitration_id, bytes(data))

    def _resize(self, frame: CanFrame, rng: random.Random) -> CanFrame:
        n = rng.choice([d for d in range(9) if d != len(frame.data)])
        data = (frame.data + bytes(rng.randrange(256) for _ in range(8)))[:n]
        return CanFrame(frame.arbitration_id, data)


def random_episodes(rng: random.Random, cycles: int) -> list[Episode]:
    """Seeded random episodes covering ``cycles`` cycles (mostly normal traffic between)."""
    out: list[Episode] = []
    total = 0
    while total < cycles:
        kind = "normal" if rng.random() < 0.35 else rng.choice(EPISODE_KINDS)
        n = min(cycles - total, rng.randint(1, 60 if kind == "silence" else 120))
        out.append(Episode(kind, n, rng.getrandbits(32)))
        total += n
    return out


def state_differences(py: EcuTask, c: CEcuTask) -> list[str]:
    """Names of the state fields in which the two tasks differ (empty: identical)."""
    names = ("cycle", "state", "force_raw", "voltage_raw", "drive_enable", "saturation_count",
             "gradient_errors", "stiffness_errors", "stiffness_fail_run", "force_sensor_failed",
             "fault_latched", "fault_actuator_lost", "force_valid_run", "force_age_cycles",
             "force_timed_out", "driver_status", "driver_watchdog_reports", "model_force_raw",
             "request_last_valid_raw", "request_in_use_raw", "request_qualified",
             "request_valid_run", "degraded_cycles", "rate_errors", "force_estimated",
             "estimated_force_raw", "spindle_raw")
    diffs = [n for n in names if getattr(py, n) != getattr(c, n)]
    if py.actuator_lost() != c.actuator_lost():
        diffs.append("actuator_lost()")
    if {n: int(getattr(py.estimator, n)) for n in ESTIMATOR_FIELDS} != c.estimator_state:
        diffs.append("estimator")
    # the controller's state: both tasks reset it on READY -> ACTIVE, the only way into
    # the running states; outside them the Python task keeps it over a power-on reset
    if py.state in (EcuState.ACTIVE, EcuState.DEGRADED) and (
            python_controller_state(py.controller) != c.controller_state):
        diffs.append("controller_state")
    if py.status_signals() != c.status_signals():
        diffs.append("status_signals()")
    if py.rx.keys() != c.rx.keys():
        diffs.append("rx")
    else:
        for name, res in py.rx.items():
            other = c.rx[name]
            fields = ("status", "values", "frames", "e2e_error", "range_error", "length_errors",
                      "cycles_since_valid", "timed_out", "rate_error")
            diffs += [f"rx[{name}].{f}" for f in fields if getattr(res, f) != getattr(other, f)]
    return diffs


@dataclass
class Comparison:
    """Result of a comparison run."""

    cycles: int = 0
    frames_in: int = 0
    frames_out: int = 0
    mismatches: int = 0  # cycles in which outputs or state differ
    first: str | None = None  # the first mismatch, described
    running_cycles: int = 0  # cycles the controller ran (ACTIVE or DEGRADED)
    voltages: set[int] = field(default_factory=set)  # the distinct voltage raw commanded


def compare_episodes(episodes: Sequence[Episode], *, seed: int = 0, config: EcuConfig | None = None,
                     stiffness: StiffnessTable | None = None,
                     controller: RawController | None = None,
                     check_state_every: int = 1) -> Comparison:
    """Step both tasks through ``episodes`` (traffic seeded with ``seed``) and compare
    their outputs every cycle and their state every ``check_state_every`` cycles.
    ``controller``: one the C ECU implements (default the ECU's default); the Python
    task steps it, the C task copies its constants."""
    contract = load_contract()
    stiffness = stiffness if stiffness is not None else default_table()
    controller = controller if controller is not None else make_ecu_controller()
    py = EcuTask(controller, config, contract, stiffness)
    c = CEcuTask(controller, config, contract, stiffness)
    traffic = Traffic(contract, stiffness, seed)
    result = Comparison()
    for episode in episodes:
        for frames, reset in traffic.cycles(episode):
            if reset:
                py.reset()
                c.reset()
            out_py = py.step(frames)
            out_c = c.step(frames)
            result.cycles += 1
            result.frames_in += len(frames)
            result.frames_out += len(out_py)
            if py.state in (EcuState.ACTIVE, EcuState.DEGRADED):
                result.running_cycles += 1
                result.voltages.add(py.voltage_raw)
            diffs = [] if out_py == out_c else ["tx frames"]
            if result.cycles % check_state_every == 0:
                diffs += state_differences(py, c)
            if diffs:
                result.mismatches += 1
                if result.first is None:
                    result.first = (f"cycle {py.cycle - 1} ({episode.kind}): {', '.join(diffs)}; "
                                    f"in {frames}; python {out_py}; c {out_c}")
    return result


def random_traffic(cycles: int, seed: int) -> list[list[CanFrame]]:
    """The receive frames, per cycle, of about ``cycles`` cycles of seeded random episodes
    without the power-on resets (a run on the target resets once, at its start): the
    test vectors of `emb-hil firmware check --random`."""
    rng = random.Random(seed)
    episodes = [e for e in random_episodes(rng, cycles) if e.kind != "reset"]
    traffic = Traffic(load_contract(), default_table(), rng.getrandbits(32))
    return [frames for episode in episodes for frames, _reset in traffic.cycles(episode)]


def compare_random(cycles: int, seed: int, check_state_every: int = 1,
                   controller: RawController | None = None) -> int:
    """Mismatching cycles of ``cycles`` cycles of seeded random traffic (0: bit-exact),
    with ``controller`` (default the table law; see :func:`compare_episodes`)."""
    rng = random.Random(seed)
    return compare_episodes(random_episodes(rng, cycles), seed=rng.getrandbits(32),
                            controller=controller, check_state_every=check_state_every).mismatches
