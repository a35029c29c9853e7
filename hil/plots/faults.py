"""PNG of one fault run against the fault-free run (matplotlib, Agg)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from firmware_model.com_contract import DriverStatus, EcuState  # noqa: E402
from firmware_model.scaling import VOLTAGE  # noqa: E402
from hil.reliability.loop import PERIOD_S, LoopTrace, Reaction  # noqa: E402


def plot_fault_run(reaction: Reaction, trace: LoopTrace, nominal: LoopTrace, path: str | Path) -> None:
    """Clamp force, voltages and the ECU / driver states, injection and reaction marked."""
    t_ms = np.arange(trace.ecu_state.size) * PERIOD_S * 1e3
    fig, axes = plt.subplots(4, 1, figsize=(10, 9.5), sharex=True,
                             gridspec_kw={"height_ratios": [3, 3, 1.4, 1.4]})
    ax = axes[0]
    ax.plot(t_ms, nominal.clamp_force_n / 1e3, label="fault-free", color="0.6")
    ax.plot(t_ms, trace.clamp_force_n / 1e3, label="with fault")
    ax.plot(t_ms, trace.request_raw / 1e3, "--", label="request", color="k", lw=0.8)
    ax.set_ylabel("clamp force (kN)")
    ax.legend(loc="best")
    ax = axes[1]
    ax.plot(t_ms, nominal.corner_voltage_raw * VOLTAGE.lsb, label="applied, fault-free", color="0.6")
    ax.plot(t_ms, trace.ecu_voltage_raw * VOLTAGE.lsb, label="ECU command", lw=0.8)
    ax.plot(t_ms, trace.corner_voltage_raw * VOLTAGE.lsb, label="applied by the driver")
    ax.set_ylabel("motor voltage (V)")
    ax.legend(loc="best")
    for ax, values, enum, label in (
        (axes[2], trace.ecu_state, EcuState, "ECU state"),
        (axes[3], trace.corner_driver_status, DriverStatus, "driver status"),
    ):
        ax.step(t_ms, values, where="post", label=label)
        ax.set_yticks([int(e) for e in enum])
        ax.set_yticklabels([e.name for e in enum], fontsize=7)
        ax.set_ylabel(label)
    axes[3].set_xlabel("time (ms)")
    k0 = reaction.inject_cycle
    for ax in axes:
        ax.grid(True, alpha=0.4)
        ax.axvline(k0, color="r", lw=0.8)
        if reaction.reaction_cycles is not None:
            ax.axvline(k0 + reaction.reaction_cycles, color="m", lw=0.8, ls=":")
    axes[0].set_title(
        f"{reaction.spec}\ninjected at {k0} ms (red); detected +{reaction.detect_cycles}, "
        f"safe state +{reaction.reaction_cycles} cycles (magenta)", fontsize=9
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
