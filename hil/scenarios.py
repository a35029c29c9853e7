"""Named clamp-force command scenarios (what the VCU asks the brake for).

Each scenario is a frozen dataclass with ``name``, ``description``, ``duration_s`` and
``request_n(t_s)`` (the commanded clamp force in N at simulated time ``t_s``, defined
for every real ``t_s``; 0 before the command starts). The VCU samples it every 10 ms
and rounds it to the CAN signal (1 N); see docs/architecture.md, cycle semantics.

Two more fields feed the metrics (:mod:`hil.sim.metrics`): ``start_s``, when the command
first leaves 0, and ``settle_from_s``, the time of its last change of shape (the step,
the end of the ramp, the release); settling is measured from there.

=============  ==========================================================================
name           command
=============  ==========================================================================
paper-fig7     step 0 -> 10 kN at 0.1 s, held to 0.6 s (the paper's Fig. 7 starts its
               command at 0.1 s; 0.6 s is the time axis of its Figs. 4 and 7-9; 10 kN is
               a firm stop for one corner and well inside the ~24 kN the paper's Fig. 4
               reaches at 20 V)
step           step 0 -> 20 kN at 0.05 s, held to 0.5 s (large step, near full braking)
ramp           0 -> 20 kN at 80 kN/s from 0.05 s (0.25 s ramp), held to 0.6 s
sine           10 kN preload from 0.05 s, then 10 kN + 5 kN sin(2 pi 2 Hz (t - 0.3 s))
               from 0.3 s to 1.3 s (ABS-like modulation, two periods)
release        15 kN from 0.05 s, released to 0 at 0.3 s, run to 0.6 s (apply, release
               and the return into the air gap)
=============  ==========================================================================

Hard scenarios (``HARD_SCENARIOS``, beside the five; ``ALL_SCENARIOS`` holds both and
``get_scenario`` finds either). The plant tolerances, the sensor noise and the hot pad
are plant variants, not commands: hil.sim.plants (``--plant``); a hard case is a
scenario and a plant variant named together, e.g. ``--scenario hold --plant hot-pad``.

=============  ==========================================================================
name           command
=============  ==========================================================================
hold           10 kN from 0.05 s, held to 1.5 s (the long hold of the hot-pad variant:
               its pad softens by 20 % from 0.3 s to 1.3 s while the command stays)
abs-8hz        8 kN preload from 0.05 s, then 8 kN + 4 kN sin(2 pi 8 Hz (t - 0.3 s)) from
               0.3 s to 0.8 s (ABS modulation, 5-10 Hz band: four periods, peak rate
               2 pi 8 Hz x 4 kN = 201 kN/s, about what the plant makes at 20 V)
=============  ==========================================================================
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from firmware_model.errors import InputError


@dataclass(frozen=True)
class Scenario:
    """Base of every scenario: identity, length and the metric reference times."""

    name: str
    description: str
    duration_s: float
    start_s: float
    settle_from_s: float

    def request_n(self, t_s: float) -> float:  # pragma: no cover - abstract
        """Commanded clamp force (N) at time ``t_s`` (s)."""
        raise NotImplementedError

    @property
    def peak_n(self) -> float:
        """Largest command over the run (N), sampled every 0.1 ms."""
        steps = int(round(self.duration_s * 10_000))
        return max(self.request_n(k * 1e-4) for k in range(steps + 1))


@dataclass(frozen=True)
class StepScenario(Scenario):
    """0 before ``start_s``, ``level_n`` from then on; 0 again from ``release_s``."""

    level_n: float = 0.0
    release_s: float = math.inf

    def request_n(self, t_s: float) -> float:
        return self.level_n if self.start_s <= t_s < self.release_s else 0.0


@dataclass(frozen=True)
class RampScenario(Scenario):
    """Linear rise from 0 at ``start_s`` to ``level_n`` over ``ramp_s``, then held."""

    level_n: float = 0.0
    ramp_s: float = 0.1

    def request_n(self, t_s: float) -> float:
        if t_s < self.start_s:
            return 0.0
        return self.level_n * min(1.0, (t_s - self.start_s) / self.ramp_s)


@dataclass(frozen=True)
class SineScenario(Scenario):
    """``preload_n`` from ``start_s``; a sine of ``amplitude_n`` on top from ``sine_start_s``."""

    preload_n: float = 0.0
    amplitude_n: float = 0.0
    frequency_hz: float = 1.0
    sine_start_s: float = 0.0

    def request_n(self, t_s: float) -> float:
        if t_s < self.start_s:
            return 0.0
        if t_s < self.sine_start_s:
            return self.preload_n
        phase = 2.0 * math.pi * self.frequency_hz * (t_s - self.sine_start_s)
        return self.preload_n + self.amplitude_n * math.sin(phase)


def _registry(*scenarios: Scenario) -> dict[str, Scenario]:
    return {s.name: s for s in scenarios}


SCENARIOS: dict[str, Scenario] = _registry(
    StepScenario("paper-fig7", "paper Fig. 7: step to 10 kN at 0.1 s", 0.6, 0.1, 0.1,
                 level_n=10_000.0),
    StepScenario("step", "step to 20 kN at 0.05 s", 0.5, 0.05, 0.05, level_n=20_000.0),
    RampScenario("ramp", "ramp 0 -> 20 kN at 80 kN/s from 0.05 s, then held", 0.6, 0.05, 0.30,
                 level_n=20_000.0, ramp_s=0.25),
    SineScenario("sine", "10 kN preload, then 10 kN +- 5 kN at 2 Hz from 0.3 s", 1.3, 0.05, 0.3,
                 preload_n=10_000.0, amplitude_n=5_000.0, frequency_hz=2.0, sine_start_s=0.3),
    StepScenario("release", "15 kN from 0.05 s, released to 0 at 0.3 s", 0.6, 0.05, 0.3,
                 level_n=15_000.0, release_s=0.3),
)


#: Beyond the five (module docstring): a long hold and an ABS-rate modulation.
HARD_SCENARIOS: dict[str, Scenario] = _registry(
    StepScenario("hold", "10 kN from 0.05 s, held to 1.5 s (hot-pad drift)", 1.5, 0.05, 0.05,
                 level_n=10_000.0),
    SineScenario("abs-8hz", "8 kN preload, then 8 kN +- 4 kN at 8 Hz from 0.3 s (ABS)", 0.8,
                 0.05, 0.3, preload_n=8_000.0, amplitude_n=4_000.0, frequency_hz=8.0,
                 sine_start_s=0.3),
)

#: Every scenario by name: the five, then the hard ones.
ALL_SCENARIOS: dict[str, Scenario] = {**SCENARIOS, **HARD_SCENARIOS}


def get_scenario(name: str) -> Scenario:
    """The scenario called ``name`` (InputError naming the known ones otherwise)."""
    try:
        return ALL_SCENARIOS[name]
    except KeyError:
        raise InputError(
            f"scenario {name!r} is unknown (known: {', '.join(ALL_SCENARIOS)})"
        ) from None
