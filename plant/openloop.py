"""Open-loop voltage profiles of the brake corner and their gap events.

A profile is a named, frozen sequence of constant-voltage segments. ``run_profile``
integrates it from rest with the compiled fixed-step RK4 (the same step and code as
``BrakeCorner``), records every step and finds the gap events by linear interpolation
of z_s - BG between the two steps that bracket a sign change:

* gap closed: the spindle (inner pad) reaches the disc, z_s rising through BG;
* gap reopened: it leaves the disc again, z_s falling through BG.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from plant.corner import default_step_s
from plant.integrator import advance, advance_record, split_duration
from plant.model import I_I, I_W_S, I_Z_S, N_STATES, clamp_force_n, pack_params, rest_state
from plant.params import PlantParams
from plant.physics import check_physics


@dataclass(frozen=True)
class VoltageProfile:
    """Constant-voltage segments ((duration_s, voltage_v), ...) applied from t = 0."""

    name: str
    description: str
    segments: tuple[tuple[float, float], ...]

    @property
    def duration_s(self) -> float:
        return float(sum(d for d, _ in self.segments))

    @property
    def segment_ends_s(self) -> list[float]:
        """End time of each segment, s."""
        return np.cumsum([d for d, _ in self.segments]).tolist()

    def voltage_v(self, t_s: float) -> float:
        """The voltage applied at ``t_s`` (segments are [start, end); last one closed)."""
        start = 0.0
        for duration_s, voltage_v in self.segments:
            if t_s < start + duration_s:
                return voltage_v
            start += duration_s
        return self.segments[-1][1]


PROFILES: dict[str, VoltageProfile] = {
    p.name: p
    for p in (
        VoltageProfile("paper-fig4", "the paper's Fig. 4 test: +20 V 0-0.2 s, -20 V 0.2-0.4 s, "
                       "0 V to 0.6 s", ((0.2, 20.0), (0.2, -20.0), (0.2, 0.0))),
        VoltageProfile("apply-hold", "+20 V for 0.15 s, then 0 V for 0.15 s (does the clamp "
                       "back-drive the screw?)", ((0.15, 20.0), (0.15, 0.0))),
        VoltageProfile("half-voltage", "+10 V 0-0.3 s, -10 V 0.3-0.6 s, 0 V to 0.8 s",
                       ((0.3, 10.0), (0.3, -10.0), (0.2, 0.0))),
    )
}


@dataclass(frozen=True)
class OpenLoopResult:
    """Every integration step of an open-loop run (row k is the state at t_s[k])."""

    profile: VoltageProfile
    dt_s: float
    t_s: np.ndarray             # (n,) s, starts at 0
    states: np.ndarray          # (n, 13)
    voltage_v: np.ndarray       # (n,) V applied over the step that ends at t_s[k]
    clamp_force_n: np.ndarray   # (n,) N
    gap_closed_s: tuple[float, ...]
    gap_reopened_s: tuple[float, ...]
    wall_s: float               # wall time of the compiled integration only, s

    @property
    def sim_s(self) -> float:
        return float(self.t_s[-1])

    @property
    def realtime_factor(self) -> float:
        return self.sim_s / self.wall_s if self.wall_s > 0 else float("inf")

    def _segment_end_values(self, y: np.ndarray) -> list[float]:
        return [float(np.interp(t, self.t_s, y)) for t in self.profile.segment_ends_s]

    def summary(self) -> dict:
        """The figures the CLI writes as JSON (SI units)."""
        z = self.states[:, I_Z_S]
        k_peak = int(np.argmax(self.clamp_force_n))
        first = lambda xs: xs[0] if xs else None  # noqa: E731
        return {
            "profile": self.profile.name,
            "segments": [list(s) for s in self.profile.segments],
            "dt_s": self.dt_s,
            "steps": int(len(self.t_s) - 1),
            "gap_closed_s": first(self.gap_closed_s),
            "gap_reopened_s": first(self.gap_reopened_s),
            "gap_closed_all_s": list(self.gap_closed_s),
            "gap_reopened_all_s": list(self.gap_reopened_s),
            "spindle_at_segment_ends_m": self._segment_end_values(z),
            "start_spindle_m": float(z[0]),
            "final_spindle_m": float(z[-1]),
            "peak_spindle_m": float(z.max()),
            "peak_clamp_force_n": float(self.clamp_force_n[k_peak]),
            "peak_clamp_force_time_s": float(self.t_s[k_peak]),
            "peak_current_a": float(np.max(np.abs(self.states[:, I_I]))),
            "peak_motor_speed_rad_s": float(np.max(np.abs(self.states[:, I_W_S]))),
            "sim_s": self.sim_s,
            "wall_s": self.wall_s,
            "realtime_factor": self.realtime_factor,
        }


def crossings(t_s: np.ndarray, y: np.ndarray, level: float) -> tuple[list[float], list[float]]:
    """Times where ``y`` rises through / falls below ``level``, linearly interpolated.

    Rising: y[k-1] < level <= y[k]; falling: y[k-1] >= level > y[k].
    """
    below = y < level
    rising = np.nonzero(below[:-1] & ~below[1:])[0]
    falling = np.nonzero(~below[:-1] & below[1:])[0]

    def interp(ks: np.ndarray) -> list[float]:
        out = []
        for k in ks:
            y0, y1 = y[k], y[k + 1]
            frac = (level - y0) / (y1 - y0) if y1 != y0 else 0.0
            out.append(float(t_s[k] + frac * (t_s[k + 1] - t_s[k])))
        return out

    return interp(rising), interp(falling)


def run_profile(params: PlantParams, profile: VoltageProfile,
                dt_s: float | None = None) -> OpenLoopResult:
    """Integrate ``profile`` from the rest state and detect the gap events."""
    check_physics(params, "plant parameters")  # a set RK4 can run, a bounded allocation
    dt = default_step_s(params) if dt_s is None else float(dt_s)
    p = pack_params(params)
    plan = [(split_duration(d, dt), v) for d, v in profile.segments]
    n_rows = 1 + sum(n + int(last > 0) for (n, last), _ in plan)
    states = np.zeros((n_rows, N_STATES))
    states.fill(0.0)   # touch the pages now, so that the timed loop does not page-fault
    t_s = np.empty(n_rows)
    volts = np.empty(n_rows)
    # warm-up: make sure the compiled code is loaded before timing
    advance_record(rest_state(), 0.0, 1, dt, p, np.empty((1, N_STATES)), 0)
    x = rest_state()
    states[0] = x
    t_s[0] = 0.0
    volts[0] = profile.segments[0][1]
    row = 1
    t0 = 0.0
    wall = 0.0
    for (n, last), v in plan:
        start = time.perf_counter()
        advance_record(x, v, n, dt, p, states, row)
        if last > 0:
            advance(x, v, 0, dt, last, p)
            states[row + n] = x
        wall += time.perf_counter() - start
        t_s[row:row + n] = t0 + dt * np.arange(1, n + 1)
        if last > 0:
            t_s[row + n] = t0 + n * dt + last
        rows = n + int(last > 0)   # whole steps, plus the remainder step
        volts[row:row + rows] = v
        row += rows
        t0 = t_s[row - 1]
    if not np.all(np.isfinite(states)):
        raise FloatingPointError(f"open loop '{profile.name}': state diverged (dt_s = {dt})")
    force = np.array([clamp_force_n(s, p) for s in states])
    closed, reopened = crossings(t_s, states[:, I_Z_S], params.pad_gap_m)
    return OpenLoopResult(profile, dt, t_s, states, volts, force, tuple(closed),
                          tuple(reopened), wall)
