"""`emb-hil bench firmware`, host part: the ECU task's cost per cycle on this machine.

:func:`record_traffic` runs the one-process closed loop (hil.sim.closed_loop) with the
full ECU (``make_controller("ecu")``: hil.sim.loop_adapter.FullEcuCycle around the
Python EcuTask) and keeps the frames every ``step`` of the task receives, cycle by
cycle. :func:`host_figures` then steps that exact sequence, each time on a fresh task,
best of :data:`REPEATS`:

* ``python``: :class:`firmware_model.ecu.EcuTask` ``step`` per cycle (the baseline);
* ``c_wrapper``: :class:`firmware_model.ecu_c.CEcuTask` ``step`` per cycle (the cffi
  wrapper: frames packed into C structs and unpacked back per call);
* ``c_loop``: the bare ``ecu_step`` of the C firmware, called per cycle from a C loop
  over the frames packed beforehand (``ecu_c_run_cycles``, firmware_model/c_build.py);

and checks that the three send identical frames in every cycle.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from typing import Any

from firmware_model.ecu_impl import make_ecu_task
from firmware_model.frames import CanFrame

REPEATS = 3
#: the goal: the bare ecu_step at least this many times faster than the Python task
GOAL_PYTHON_OVER_C_LOOP = 50.0

Cycles = list[list[CanFrame]]


class _RecordingTask:
    """A task that keeps the frames each ``step`` receives, then steps the real task."""

    def __init__(self, task: Any) -> None:
        self.task = task
        self.rx: Cycles = []

    def step(self, rx_frames: Sequence[CanFrame]) -> list[CanFrame]:
        self.rx.append(list(rx_frames))
        return self.task.step(rx_frames)


def record_traffic(cycles: int, scenario_name: str = "paper-fig7") -> tuple[Cycles, Any, Any]:
    """The receive frames of ``cycles`` closed-loop cycles of ``scenario_name`` (its
    duration replaced by ``cycles`` ms), and the controller and stiffness table of the
    task that received them (the fresh tasks are made from the same)."""
    from hil.scenarios import get_scenario
    from hil.sim.closed_loop import DEFAULT_RATE_HZ, make_controller, run_closed_loop

    scenario = dataclasses.replace(get_scenario(scenario_name), duration_s=cycles / DEFAULT_RATE_HZ)
    loop = make_controller("ecu")
    task = loop.task
    recorder = _RecordingTask(task)
    loop.task = recorder
    run_closed_loop(scenario, loop, controller_name="ecu")
    if len(recorder.rx) != cycles:
        raise RuntimeError(f"the closed loop ran {len(recorder.rx)} cycles, not {cycles}")
    return recorder.rx, task.controller, task.stiffness


def _best_ns(run: Callable[[], tuple[int, Cycles]]) -> tuple[list[int], Cycles]:
    """Every repeat's ns (each ``run`` on a fresh task) and the first repeat's outputs."""
    walls_ns: list[int] = []
    first: Cycles | None = None
    for _ in range(REPEATS):
        wall_ns, outputs = run()
        walls_ns.append(wall_ns)
        if first is None:
            first = outputs
    assert first is not None
    return walls_ns, first


def _stepper(impl: str, rx: Cycles, controller: Any, stiffness: Any) -> Callable[[], tuple[int, Cycles]]:
    def run() -> tuple[int, Cycles]:
        step = make_ecu_task(impl, controller, stiffness=stiffness).step
        t0 = time.perf_counter_ns()
        outputs = [step(frames) for frames in rx]
        return time.perf_counter_ns() - t0, outputs

    return run


def _c_loop(rx: Cycles, controller: Any, stiffness: Any) -> Callable[[], tuple[int, Cycles]]:
    from firmware_model._ecu_c import ffi, lib

    from firmware_model.ecu_c import CEcuTask

    n = len(rx)
    per_cycle = lib.ECU_MAX_TX_FRAMES
    flat = [f for frames in rx for f in frames]
    rx_buf = ffi.new("can_frame_t[]", max(1, len(flat)))
    for slot, frame in zip(rx_buf, flat, strict=False):
        slot.id = frame.arbitration_id
        slot.dlc = len(frame.data)
        ffi.memmove(slot.data, frame.data, len(frame.data))
    n_rx = ffi.new("uint32_t[]", [len(frames) for frames in rx])
    tx_buf = ffi.new("can_frame_t[]", n * per_cycle)
    n_tx = ffi.new("uint32_t[]", n)

    def run() -> tuple[int, Cycles]:
        # a fresh task only for its C state after ecu_init, and the tables that state
        # points to (kept alive by ``task`` until the loop has run)
        task = CEcuTask(controller, stiffness=stiffness)
        state = task._s  # the ecu_state_t the wrapper steps
        t0 = time.perf_counter_ns()
        lib.ecu_c_run_cycles(state, rx_buf, n_rx, n, tx_buf, n_tx)
        wall_ns = time.perf_counter_ns() - t0
        outputs = [[CanFrame(tx_buf[k * per_cycle + i].id,
                             ffi.unpack(tx_buf[k * per_cycle + i].data, tx_buf[k * per_cycle + i].dlc))
                    for i in range(n_tx[k])] for k in range(n)]
        del task
        return wall_ns, outputs

    return run


def host_figures(cycles: int, log: Callable[[str], None]) -> dict:
    """The host section of the JSON (see the module docstring)."""
    log(f"bench firmware: host: recording {cycles} closed-loop cycles of paper-fig7 ...")
    rx, controller, stiffness = record_traffic(cycles)
    log(f"bench firmware: host: timing python, c wrapper, c loop over them, best of {REPEATS} ...")
    kinds = {"python": _stepper("python", rx, controller, stiffness),
             "c_wrapper": _stepper("c", rx, controller, stiffness),
             "c_loop": _c_loop(rx, controller, stiffness)}
    walls: dict[str, list[int]] = {}
    outputs: dict[str, Cycles] = {}
    for name, run in kinds.items():
        walls[name], outputs[name] = _best_ns(run)
    ns = {name: min(w) / cycles for name, w in walls.items()}
    differing = [k for k in range(cycles)
                 if not outputs["python"][k] == outputs["c_wrapper"][k] == outputs["c_loop"][k]]
    ratio = ns["python"] / ns["c_loop"]
    return {
        "scenario": "paper-fig7", "cycles": cycles, "repeats": REPEATS,
        "rx_frames": sum(map(len, rx)), "tx_frames": sum(map(len, outputs["python"])),
        "python_ns_per_cycle": ns["python"], "c_wrapper_ns_per_cycle": ns["c_wrapper"],
        "c_loop_ns_per_cycle": ns["c_loop"],
        "walls_ns": walls,
        "python_over_c_loop": ratio, "python_over_c_wrapper": ns["python"] / ns["c_wrapper"],
        "c_wrapper_over_c_loop": ns["c_wrapper"] / ns["c_loop"],
        "outputs_identical": not differing, "differing_cycles": len(differing),
        "first_differing_cycle": differing[0] if differing else None,
        "goal_python_over_c_loop": GOAL_PYTHON_OVER_C_LOOP,
        "goal_met": ratio >= GOAL_PYTHON_OVER_C_LOOP and not differing,
    }
