"""The figure of an `emb-hil run` (``--plot``): clamp force and voltage over simulated time."""

from __future__ import annotations

from pathlib import Path

from firmware_model.scaling import CLAMP_FORCE, VOLTAGE
from hil.nodes.factory import NodeOptions
from hil.nodes.monitor import BusMonitor


def plot(summary_monitor: BusMonitor, options: NodeOptions, path: Path, title: str) -> None:
    """Clamp force (request, measured) and voltage over simulated time; ECU states."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    traj = summary_monitor.trajectory
    t = [k * options.period_s for k in range(len(traj.voltage_raw))]
    fig, (ax_f, ax_v) = plt.subplots(2, 1, sharex=True, figsize=(9, 6.5))
    ax_f.plot(t, [CLAMP_FORCE.to_physical(r) / 1e3 for r in traj.request_raw],
              "--", label="request (VCU_BrakeRequest)")
    ax_f.plot(t, [CLAMP_FORCE.to_physical(r) / 1e3 for r in traj.force_raw],
              label="measured (CORNER_ClampForce)")
    ax_f.set_ylabel("clamp force [kN]")
    ax_f.set_title(title)
    ax_f.grid(True)
    ax_f.legend(loc="best")
    ax_v.plot(t, [VOLTAGE.to_physical(r) for r in traj.voltage_raw], color="C2",
              label="motor voltage (ECU_VoltageCmd)")
    for i, s in enumerate(summary_monitor.state_history):
        ax_v.axvline(s["t_s"], color="0.5", lw=0.8, ls=":")
        ax_v.annotate(f"ECU {s['state']}", (s["t_s"], 0.97 - 0.3 * (i % 2)),
                      xycoords=("data", "axes fraction"), fontsize=8, rotation=90,
                      va="top", ha="right", color="0.3")
    ax_v.set_xlabel("simulated time [s] (ECU cycle x 1 ms)")
    ax_v.set_ylabel("voltage [V]")
    ax_v.grid(True)
    ax_v.legend(loc="best")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
