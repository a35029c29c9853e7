"""Plots of `emb-hil compare`: force overlays per scenario and IAE / bound per controller.

* ``plot_force_overlay``: one scenario on one plant; (a) the command, the bound's
  credited force (the command where held, the full-voltage plant elsewhere; dashed) and
  every controller's true clamp force, kN; (b) each controller's error to the command, N,
  with the +-2 % settling band; (c) each controller's voltage command, V.
* ``plot_iae_ratio``: grouped bars of IAE / bound per controller, one bar per
  scenario (and plant), the line at 1 (the bound) and the issue's 1.03 goal.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from hil.sim.bound import BoundResult  # noqa: E402
from hil.sim.closed_loop import ClosedLoopResult  # noqa: E402
from hil.sim.comparison import CompareRow  # noqa: E402
from hil.sim.metrics import SETTLING_BAND  # noqa: E402

RATIO_GOAL = 1.03


def plot_force_overlay(bound: BoundResult, runs: Sequence[ClosedLoopResult], plant: str,
                       path: str | Path) -> Path:
    """Write the three-panel PNG of one scenario on one plant; returns the path."""
    fig, (ax_f, ax_e, ax_v) = plt.subplots(3, 1, figsize=(9.0, 9.5), sharex=True,
                                           gridspec_kw={"height_ratios": [1.6, 1, 1]})
    t = bound.t_s
    ax_f.plot(t, bound.command_n / 1e3, color="k", lw=1.2, label="command")
    ax_f.plot(t, bound.bound_force_n / 1e3, "--", color="0.45", lw=1.4,
              label=f"bound ({bound.voltage_limit_v:g} V, IAE {bound.iae_bound_n_s:.0f} N s)")
    band = SETTLING_BAND * float(np.max(bound.command_n))
    ax_e.axhspan(-band, band, color="0.85", label="+-2 % of peak")
    for run in runs:
        ax_f.plot(run.t_s, run.clamp_force_n / 1e3, lw=1.3, label=run.controller)
        ax_e.plot(run.t_s, run.command_n - run.clamp_force_n, lw=1.1, label=run.controller)
        ax_v.step(run.t_s[:-1], run.voltage_v, where="post", lw=0.9, label=run.controller)
    ax_f.set_ylabel("clamp force [kN]")
    ax_f.set_title("(a) command, bound trajectory and clamp force", fontsize=10, loc="left")
    ax_f.legend(loc="lower right", fontsize=8)
    ax_e.set_ylabel("command - force [N]")
    lim = max(4.0 * band, 1.0)
    ax_e.set_ylim(-lim, lim)
    ax_e.set_title("(b) tracking error (clipped to +-8 % of peak)", fontsize=10, loc="left")
    ax_e.legend(loc="upper right", fontsize=8)
    ax_v.set_ylabel("voltage command [V]")
    ax_v.set_xlabel("time [s]")
    ax_v.set_title("(c) motor voltage command (held per cycle)", fontsize=10, loc="left")
    for ax in (ax_f, ax_e, ax_v):
        ax.grid(True, alpha=0.35)
        ax.set_xlim(float(t[0]), float(t[-1]))
    fig.suptitle(f"EMB closed loop against the full-voltage bound: scenario '{bound.scenario}', "
                 f"plant '{plant}'", fontsize=11)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_iae_ratio(rows: Sequence[CompareRow], path: str | Path) -> Path:
    """Write the grouped bar chart of IAE / bound; returns the path."""
    controllers = list(dict.fromkeys(r.controller for r in rows))
    cases = list(dict.fromkeys((r.scenario, r.plant) for r in rows))
    ratio = {(r.controller, r.scenario, r.plant): r.iae_ratio for r in rows}
    width = 0.8 / max(1, len(cases))
    fig, ax = plt.subplots(figsize=(max(7.0, 1.2 + 0.35 * len(controllers) * len(cases)), 5.0))
    x = np.arange(len(controllers))
    for i, (scenario, plant) in enumerate(cases):
        values = [ratio.get((c, scenario, plant), np.nan) for c in controllers]
        label = scenario if plant == "nominal" else f"{scenario} @ {plant}"
        ax.bar(x + (i - (len(cases) - 1) / 2) * width, values, width, label=label)
    ax.axhline(1.0, color="k", lw=1.0, label="bound")
    ax.axhline(RATIO_GOAL, color="tab:red", lw=1.0, ls="--", label=f"goal {RATIO_GOAL:g} x bound")
    finite = [v for v in ratio.values() if np.isfinite(v)]
    top = max([RATIO_GOAL, *finite]) if finite else 2.0
    bottom = min([0.9, *finite]) if finite else 0.9
    ax.set_ylim(bottom * 0.98, top * 1.05 + 0.02)
    ax.set_xticks(x, controllers)
    ax.set_ylabel("IAE / bound [-]")
    ax.set_title("IAE relative to the full-voltage lower bound (1 = the physical limit)", fontsize=11)
    ax.grid(True, axis="y", alpha=0.35)
    ax.legend(fontsize=8, ncol=2, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def overlay_file_name(scenario: str, plant: str) -> str:
    """The overlay PNG's name in the plot directory."""
    return f"force_{scenario}.png" if plant == "nominal" else f"force_{scenario}@{plant}.png"


IAE_RATIO_FILE = "iae_ratio.png"
