"""The ECU node: the ECU task (:class:`firmware_model.ecu.EcuTask`, or the C firmware with
``--impl c``: :mod:`firmware_model.ecu_impl`) with the integer controller chosen by
``--controller`` (:mod:`firmware_model.controllers`; default the paper's table law).

* lockstep: cycle k runs as soon as its inputs are complete: CORNER_ClampForce of
  cycle k, plus CORNER_MotorState and VCU_BrakeRequest when k % 10 == 0
  (architecture.md, cycle semantics). Every frame that arrives after the ECU sent
  ECU_VoltageCmd of cycle k - 1 belongs to cycle k. The frames go to
  ``EcuTask.step`` in identifier order (COM buckets them per identifier anyway).
* realtime: ``tick`` is the 1 kHz task; it runs one cycle on whatever arrived
  since the previous tick (missing frames are the COM layer's timeouts).

Per receive channel the node counts E2E errors, range errors, wrong lengths and
timed-out cycles, and keeps the last cycle that had a valid frame; it records the
state machine's transitions (cycle, state).
"""

from __future__ import annotations

from collections import Counter

from firmware_model.com_contract import CORNER_CLAMP_FORCE, CORNER_MOTOR_STATE, VCU_BRAKE_REQUEST, period_cycles
from firmware_model.ecu import EcuTask
from firmware_model.ecu_impl import DEFAULT_ECU_IMPL, make_ecu_task
from firmware_model.frames import CanFrame
from firmware_model.controllers import make_ecu_controller
from firmware_model.stiffness_table import StiffnessTable, default_table
from hil.nodes.base import count_rx_checks
from hil.nodes.monitor import ID_FORCE, ID_MOTOR, ID_REQUEST

INPUT_EVERY = period_cycles(CORNER_MOTOR_STATE)  # MotorState and BrakeRequest: every 10th cycle


def _stiffness(params_path) -> StiffnessTable:  # noqa: ANN001 - a path or None
    """The packaged calibration, or with ``--params`` the one built from that brake
    (:func:`plant.calibration.table_for_params`; it imports the plant model, so only then)."""
    if params_path is None:
        return default_table()
    from plant.calibration import table_for_params

    return table_for_params(params_path)


class EcuNode:
    """See the module docstring."""

    name = "ecu"
    rx_ids = (ID_FORCE, ID_MOTOR, ID_REQUEST)
    skip_missed = True  # realtime: a release late by a whole period is dropped

    def __init__(self, task: EcuTask, period_s: float = 1e-3, cycles: int | None = None,
                 spin_s: float = 0.0, impl: str = DEFAULT_ECU_IMPL) -> None:
        self.task = task
        self.impl = impl  # which implementation ``task`` is (firmware_model.ecu_impl)
        self.period_s = period_s
        self.phase_s = period_s / 2  # realtime: released half a period after the corner
        self.cycles = cycles  # realtime: ticks to run (None: until stopped)
        self.spin_s = spin_s  # realtime: busy-poll before each release (s)
        self._rx: list[CanFrame] = []
        self._have: set[int] = set()
        self.errors: dict[str, Counter[str]] = {
            n: Counter() for n in (CORNER_CLAMP_FORCE, CORNER_MOTOR_STATE, VCU_BRAKE_REQUEST)
        }
        self.state_history: list[dict] = []
        self.last_valid_cycle: dict[str, int | None] = {n: None for n in self.errors}
        self.extra_frames = 0  # lockstep: frames beyond one per identifier in a cycle

    @classmethod
    def create(cls, options) -> EcuNode:  # noqa: ANN001 - hil.nodes.factory.NodeOptions
        controller = make_ecu_controller(options.controller, options.tables_path)
        stiffness = _stiffness(options.params_path)  # calibrated to the run's brake
        warm_up = make_ecu_controller(options.controller, options.tables_path)  # own state
        make_ecu_task(options.ecu_impl, warm_up, stiffness=stiffness).step([])
        return cls(make_ecu_task(options.ecu_impl, controller, stiffness=stiffness),
                   options.period_s, options.cycles, options.spin_s, options.ecu_impl)

    @property
    def finished(self) -> bool:
        """Realtime: ``cycles`` ticks done. Lockstep: never (paced by the corner)."""
        return self.cycles is not None and self.task.cycle >= self.cycles

    @property
    def cycle(self) -> int:
        return self.task.cycle

    def required_ids(self, cycle: int) -> frozenset[int]:
        if cycle % INPUT_EVERY == 0:
            return frozenset((ID_FORCE, ID_MOTOR, ID_REQUEST))
        return frozenset((ID_FORCE,))

    def _run_cycle(self, frames: list[CanFrame]) -> list[CanFrame]:
        k = self.task.cycle
        out = self.task.step(frames)
        for name, res in self.task.rx.items():
            count_rx_checks(self.errors.setdefault(name, Counter()), res)
            if res.valid:
                self.last_valid_cycle[name] = k
        state = self.task.state.name
        if not self.state_history or self.state_history[-1]["state"] != state:
            self.state_history.append({"cycle": k, "state": state})
        return out

    # lockstep
    def start(self) -> list[CanFrame]:
        return []

    def on_frame(self, frame: CanFrame) -> list[CanFrame]:
        if frame.arbitration_id in self._have:
            self.extra_frames += 1
        self._have.add(frame.arbitration_id)
        self._rx.append(frame)
        if not self.required_ids(self.task.cycle) <= self._have:
            return []
        frames = sorted(self._rx, key=lambda f: f.arbitration_id)
        self._rx, self._have = [], set()
        return self._run_cycle(frames)

    # realtime
    def tick(self, rx: list[CanFrame]) -> list[CanFrame]:
        if self.finished:
            return []
        return self._run_cycle(rx)

    def stats(self) -> dict:
        return {
            "impl": self.impl,
            "cycles": self.task.cycle,
            "final_state": self.task.state.name,
            "saturation_count": self.task.saturation_count,
            "rx_checks": {n: dict(c) for n, c in self.errors.items()},
            "state_history": self.state_history,
            "last_valid_cycle": self.last_valid_cycle,
            "extra_frames": self.extra_frames,
        }
