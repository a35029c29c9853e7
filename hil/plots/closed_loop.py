"""Report plot of a closed-loop run: the paper's Figs. 7-9 plus the voltage command.

Panels (shared time axis, ms ticks in s): (a) command and clamp force, kN (Fig. 7);
(b) spindle position, mm (Fig. 8); (c) motor speed, rad/s (Fig. 9); (d) the motor
voltage command, V (held per cycle). Optional overlays (``others``) draw further runs
of the same scenario, e.g. the float reference beside the integer controller.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from hil.sim.closed_loop import ClosedLoopResult  # noqa: E402


def plot_closed_loop(result: ClosedLoopResult, path: str | Path, metrics: dict | None = None,
                     others: Sequence[ClosedLoopResult] = ()) -> Path:
    """Write the four-panel PNG of ``result`` to ``path``; returns the path."""
    fig, axes = plt.subplots(4, 1, figsize=(8.5, 10.5), sharex=True,
                             gridspec_kw={"height_ratios": [1.4, 1, 1, 1]})
    runs = [result, *others]
    styles = ["-", "--", ":", "-."]
    t = result.t_s
    ax = axes[0]
    ax.plot(t, result.command_n / 1e3, color="k", lw=1.2, label="command (VCU request)")
    for run, style in zip(runs, styles):
        ax.plot(run.t_s, run.clamp_force_n / 1e3, style, lw=1.5,
                label=f"clamp force, {run.controller or 'controller'}")
    ax.set_ylabel("clamp force [kN]")
    ax.set_title("(a) command input and clamping force (paper Fig. 7)", fontsize=10)
    ax.legend(loc="lower right", fontsize=8)
    summary = ""
    if metrics:
        summary = "   ".join(
            f"{label} {_fmt(metrics.get(key), unit)}"
            for key, label, unit in (
                ("iae_n_s", "IAE", "N s"), ("overshoot_pct", "overshoot", "%"),
                ("rise_time_s", "rise 10-90 %", "s"), ("settling_time_s", "settling 2 %", "s"),
                ("steady_state_error_n", "steady-state error", "N"),
                ("max_abs_voltage_v", "max |V|", "V"),
            )
        )
    for run, style in zip(runs, styles):
        axes[1].plot(run.t_s, run.spindle_position_m * 1e3, style, lw=1.3, label=run.controller)
        axes[2].plot(run.t_s, run.motor_speed_rad_s, style, lw=1.3, label=run.controller)
        axes[3].step(run.t_s[:-1], run.voltage_v, style, where="post", lw=1.0, label=run.controller)
    axes[1].set_ylabel("spindle position [mm]")
    axes[1].set_title("(b) spindle position (paper Fig. 8)", fontsize=10)
    axes[2].set_ylabel("motor speed [rad/s]")
    axes[2].set_title("(c) motor speed (paper Fig. 9)", fontsize=10)
    axes[3].set_ylabel("voltage command [V]")
    axes[3].set_title("(d) motor voltage command (held per 1 ms cycle)", fontsize=10)
    axes[3].set_xlabel("time [s]")
    for ax in axes:
        ax.grid(True, alpha=0.35)
        ax.set_xlim(float(t[0]), float(t[-1]))
    if others:
        for ax in axes[1:]:
            ax.legend(loc="best", fontsize=8)
    fig.suptitle(f"EMB closed loop: scenario '{result.scenario}', {result.rate_hz} Hz controller",
                 fontsize=12, y=0.995)
    if summary:
        fig.text(0.5, 0.962, summary, ha="center", va="top", fontsize=8, color="0.25")
    fig.tight_layout(rect=(0, 0, 1, 0.955))
    path = Path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _fmt(value: float | None, unit: str) -> str:
    if value is None or (isinstance(value, float) and not np.isfinite(value)):
        return "n/a"
    return f"{value:.4g} {unit}"
