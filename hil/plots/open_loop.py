"""PNG of an open-loop run in the layout of the paper's Fig. 4: voltage, spindle
position and clamp force against time (plus motor current and speed), events marked."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from plant.model import I_I, I_W_S, I_Z_S  # noqa: E402
from plant.openloop import OpenLoopResult  # noqa: E402


def plot_openloop(result: OpenLoopResult, path: str | Path, params_label: str = "default",
                  gap_m: float | None = None) -> Path:
    """Write the figure to ``path`` (PNG) and return the path."""
    path = Path(path)
    t = result.t_s
    z_mm = result.states[:, I_Z_S] * 1e3
    f_kn = result.clamp_force_n * 1e-3
    fig, axes = plt.subplots(4, 1, figsize=(8.5, 10.0), sharex=True,
                             gridspec_kw={"height_ratios": [1, 1.4, 1.4, 1.2]})
    ax_v, ax_z, ax_f, ax_m = axes
    s = result.summary()
    fig.suptitle(f"EMB corner, open loop '{result.profile.name}' (full nonlinear model, "
                 f"RK4 dt = {result.dt_s * 1e6:.2f} us)\nparameters: {params_label}",
                 fontsize=11)

    ax_v.step(t, result.voltage_v, where="pre", color="tab:blue", lw=1.5)
    ax_v.set_ylabel("motor voltage [V]")
    ax_v.set_title("(a) input voltage", fontsize=10, loc="left")

    ax_z.plot(t, z_mm, color="tab:green", lw=1.5, label="spindle position $z_s$")
    if gap_m is not None:
        ax_z.axhline(gap_m * 1e3, color="0.4", ls=":", lw=1.0,
                     label=f"pad gap BG = {gap_m * 1e3:.3f} mm")
    ax_z.axhline(0.0, color="0.7", lw=0.8)
    for t_end, z_end in zip(result.profile.segment_ends_s, s["spindle_at_segment_ends_m"]):
        ax_z.plot([t_end], [z_end * 1e3], "o", color="tab:green", ms=4)
        ax_z.annotate(f"{z_end * 1e3:.3f} mm", (t_end, z_end * 1e3), xytext=(-6, 8),
                      textcoords="offset points", ha="right", fontsize=8)
    ax_z.set_ylabel("spindle position [mm]")
    ax_z.set_title("(b) spindle position", fontsize=10, loc="left")

    ax_f.plot(t, f_kn, color="tab:red", lw=1.5, label="clamp force")
    ax_f.annotate(f"peak {s['peak_clamp_force_n'] / 1e3:.2f} kN\nat "
                  f"{s['peak_clamp_force_time_s']:.3f} s",
                  (s["peak_clamp_force_time_s"], s["peak_clamp_force_n"] / 1e3),
                  xytext=(s["peak_clamp_force_time_s"] + 0.15 * t[-1],
                          0.55 * s["peak_clamp_force_n"] / 1e3),
                  textcoords="data", fontsize=9,
                  arrowprops={"arrowstyle": "->", "color": "0.3", "lw": 0.8})
    ax_f.set_ylabel("clamp force [kN]")
    ax_f.set_title("(c) clamping force", fontsize=10, loc="left")

    ax_m.plot(t, result.states[:, I_I], color="tab:purple", lw=1.2, label="current [A]")
    ax_m.set_ylabel("motor current [A]")
    ax_m2 = ax_m.twinx()
    ax_m2.plot(t, result.states[:, I_W_S], color="tab:orange", lw=1.2,
               label="speed [rad/s]")
    ax_m2.set_ylabel("motor speed [rad/s]")
    ax_m.set_title("(d) motor current and speed", fontsize=10, loc="left")
    h1, l1 = ax_m.get_legend_handles_labels()
    h2, l2 = ax_m2.get_legend_handles_labels()
    ax_m.legend(h1 + h2, l1 + l2, loc="upper right", fontsize=8)
    ax_m.set_xlabel("time [s]")

    for ax in axes:
        ax.grid(True, alpha=0.4)
        for i, tc in enumerate(result.gap_closed_s):
            ax.axvline(tc, color="k", ls="--", lw=0.8,
                       label=f"gap closed {tc:.4f} s" if i == 0 else None)
        for i, to in enumerate(result.gap_reopened_s):
            ax.axvline(to, color="k", ls="-.", lw=0.8,
                       label=f"gap reopened {to:.4f} s" if i == 0 else None)
    for ax in (ax_z, ax_f):
        ax.legend(loc="best", fontsize=8)
    ax_v.legend(loc="upper right", fontsize=8)
    ax_m.set_xlim(0.0, t[-1])
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path
