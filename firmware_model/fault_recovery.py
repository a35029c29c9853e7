"""The way out of FAULT: the recovery run, and the latch of a fault that keeps coming back.

Integer counters only, one update per 1 ms task cycle spent in FAULT (the calibration
is :class:`firmware_model.ecu_config.EcuConfig`; the rule is transition 2 of
:mod:`firmware_model.ecu`):

* the *run* counts healthy cycles since entering FAULT (``cycles``, saturating at
  1 000 000) and the valid, healthy MotorState frames among them (``motor_frames``);
  evidence against the inputs restarts it, a cycle without evidence either way (a
  force frame late inside its timeout) leaves it as it is;
* the run is *complete* at ``fault_recovery_frames`` cycles with
  ``fault_recovery_motor_frames`` MotorState frames, unless the FAULT is latched;
* *latched*: the ``fault_retry_limit``-th entry into FAULT within
  ``fault_retry_window_cycles`` cycles keeps it for good (until the ECU's reset).
"""

from __future__ import annotations

from firmware_model.ecu_config import EcuConfig

_CAP = 1_000_000


class FaultRecovery:
    """Recovery run and retry latch of one ECU (see the module docstring)."""

    def __init__(self, config: EcuConfig) -> None:
        self.config = config
        self.cycles = 0  # healthy cycles in the run since entering FAULT
        self.motor_frames = 0  # valid, healthy MotorState frames in that run
        self.latched = False  # FAULT entered fault_retry_limit times within the window
        self._entries: tuple[int, ...] = ()  # cycles of the last FAULT entries

    def enter(self, cycle: int) -> None:
        """FAULT entered from a running state in task cycle ``cycle``: a fresh run; the
        entry counts toward the latch."""
        cfg = self.config
        self.restart()
        self._entries = (self._entries + (cycle,))[-cfg.fault_retry_limit:]
        if (len(self._entries) == cfg.fault_retry_limit
                and cycle - self._entries[0] < cfg.fault_retry_window_cycles):
            self.latched = True

    def restart(self) -> None:
        """Evidence against the inputs: the run starts again from 0."""
        self.cycles = self.motor_frames = 0

    def update(self, evidence: int, motor_ok_frame: bool) -> None:
        """One cycle in FAULT: ``evidence`` +1 healthy (counts), -1 unhealthy (restarts),
        0 neither; ``motor_ok_frame``: the cycle brought a valid, healthy MotorState."""
        if evidence > 0:
            self.cycles = min(self.cycles + 1, _CAP)
            self.motor_frames = min(self.motor_frames + int(motor_ok_frame), _CAP)
        elif evidence < 0:
            self.restart()

    @property
    def complete(self) -> bool:
        """The run is long enough (and the FAULT not latched)."""
        cfg = self.config
        return (not self.latched and self.cycles >= cfg.fault_recovery_frames
                and self.motor_frames >= cfg.fault_recovery_motor_frames)
