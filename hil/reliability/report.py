"""The reliability report: a registry of fault experiments and the table they produce.

Each :class:`Experiment` is one SPEC injected into the in-process closed loop
(:mod:`hil.reliability.loop`) at ``INJECT_CYCLE`` (0.4 s into a 10 kN brake application,
steady force), plus what the design promises for it (``expect``). ``emb-hil faults
loop --fault SPEC`` reruns one line; ``emb-hil faults report`` all of them and the
E2E statistics (:mod:`hil.reliability.e2e_coverage`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from firmware_model.com import TASK_PERIOD_MS
from firmware_model.com_contract import load_contract
from firmware_model.errors import InputError
from hil.reliability.loop import FaultLoop, LoopTrace, Reaction, measure_reaction
from hil.faults.spec import FaultPlan, parse_fault_spec

INJECT_CYCLE = 400
RUN_CYCLES = 700


@dataclass(frozen=True)
class Experiment:
    """One line of the report: a fault, its frame and the design's promise."""

    name: str
    spec: str
    expect: str


EXPERIMENTS: tuple[Experiment, ...] = (
    Experiment("force frame lost once", "drop@CORNER_ClampForce:start=400,count=1",
               "tolerated: last value held, no FAULT"),
    Experiment("force frames lost, 2 in a row", "drop@CORNER_ClampForce:start=400,count=2",
               "tolerated (timeout is 3 cycles)"),
    Experiment("force frames lost, burst of 5", "drop@CORNER_ClampForce:start=400,count=5",
               "DEGRADED on the estimated force (spindle) on the 3rd missing cycle; kept for the rest of the "
               "application (a sensor that came back is not trusted again)"),
    Experiment("force sensor silent", "drop@CORNER_ClampForce:start=400",
               "DEGRADED on the estimated force (spindle) within the 3-cycle sensor timeout; the request held"),
    Experiment("force frames 10 % random loss", "seed=1; drop@CORNER_ClampForce:start=400,p=0.1",
               "tolerated unless 3 in a row"),
    Experiment("force frame 1 bit flipped once", "flip@CORNER_ClampForce:start=400,count=1",
               "WRONGCRC, value held, E2E flag in ECU_Status"),
    Experiment("force frames all corrupted (1 bit)", "seed=2; flip@CORNER_ClampForce:start=400",
               "DEGRADED on the estimated force (spindle) within 3 cycles"),
    Experiment("force frames 3-bit corruption", "seed=3; flip@CORNER_ClampForce:start=400,bits=3",
               "DEGRADED on the estimated force (spindle) within 3 cycles"),
    Experiment("force counter frozen (sender)", "counter@CORNER_ClampForce:start=400,mode=freeze",
               "REPEATED -> DEGRADED on the estimated force (spindle)"),
    Experiment("force frame repeated (stale)", "counter@CORNER_ClampForce:start=400,mode=repeat",
               "REPEATED -> DEGRADED on the estimated force (spindle)"),
    Experiment("force counter jumps by 5", "counter@CORNER_ClampForce:start=400,mode=skip,by=5",
               "WRONGSEQUENCE -> DEGRADED on the estimated force (spindle)"),
    Experiment("force frames 5 ms late", "delay@CORNER_ClampForce:start=400,ms=5",
               "gap of 5 cycles -> DEGRADED on the estimated force (spindle); frames then arrive late but in order"),
    Experiment("force frames jitter 0..3 ms", "seed=4; delay@CORNER_ClampForce:start=400,jitter=3",
               "reordering -> E2E sequence errors"),
    Experiment("babbler on the force ID", "seed=5; babble@CORNER_ClampForce:start=400,id=0x0B0,n=3,dlc=4,max=600",
               "receive-rate check: no frame of an over-full cycle used, so no garbage ever "
               "reaches the controller; the channel times out -> DEGRADED on the estimated force (spindle)"),
    Experiment("force sensor stuck at 5 kN", "stuck@CORNER_ClampForce:start=400,value=5000",
               "valid CRC, so E2E cannot see it; the gradient check rejects the 5 kN jump -> "
               "DEGRADED on the estimated force (spindle), 10 kN held"),
    Experiment("force sensor stuck at 11 kN (1 kN off)", "stuck@CORNER_ClampForce:start=400,value=11000",
               "plausible as a step; the stiffness check (force vs spindle position, every "
               "10 cycles) fails twice -> FAULT + 0 V, latched (force and spindle disagree: "
               "no braking on the estimate)"),
    Experiment("motor state silent", "drop@CORNER_MotorState:start=40",
               "FAULT + 0 V at the 30-cycle motor-state timeout"),
    Experiment("brake request silent", "drop@VCU_BrakeRequest:start=40",
               "DEGRADED at the 30-cycle request timeout; hold 200 cycles, then ramp"),
    Experiment("voltage command lost", "drop@ECU_VoltageCmd:start=400",
               "corner driver watchdog: 0 V within 3 cycles; the ECU sees WATCHDOG in 2 "
               "MotorState frames -> FAULT (actuator lost) at +20"),
    Experiment("voltage command corrupted", "seed=6; flip@ECU_VoltageCmd:start=400",
               "corner rejects (WRONGCRC), watchdog 0 V within 3 cycles; ECU FAULT (actuator "
               "lost) at +20"),
    Experiment("voltage commands lost from power-on", "drop@ECU_VoltageCmd",
               "corner watchdog from power-on: WATCHDOG and 0 V in its 3rd silent cycle; "
               "the ECU sees it in 2 MotorState reports -> FAULT (actuator lost) at +20"),
    Experiment("voltage commands lost 3 of every 10", "drop@ECU_VoltageCmd:start=401,count=3,every=10",
               "each episode trips the watchdog and the next MotorState reports it, even "
               "when it ended before -> FAULT (actuator lost) at the 2nd report"),
    Experiment("voltage commands lost 3 of every 20", "drop@ECU_VoltageCmd:start=401,count=3,every=20",
               "a trip in every second report: 2 WATCHDOG reports within the last 4 -> FAULT "
               "(actuator lost)"),
    Experiment("babbler on the command ID, ECU in FAULT",
               "seed=8; babble@ECU_VoltageCmd:start=450,id=0x0A0,n=3,dlc=4,max=100000; "
               "drop@CORNER_ClampForce:start=400; drop@CORNER_MotorState:start=40",
               "corner receive-rate check: no frame of an over-full cycle used; watchdog 0 V; "
               "0 cycles of drive while the ECU commands DriveEnable 0"),
    Experiment("driver FAULT in one MotorState report",
               "stuck@CORNER_MotorState:start=40,count=1,byte=1,len=1,shift=4,width=4,value=4",
               "FAULT + 0 V at once; back to ACTIVE after 20 healthy cycles with 2 good reports"),
    Experiment("driver FAULT in every other MotorState report",
               "stuck@CORNER_MotorState:start=40,count=1,every=2,byte=1,len=1,shift=4,width=4,value=4",
               "FAULT + 0 V; no recovery run completes (it needs 2 good reports in a row): "
               "stays in FAULT"),
    Experiment("force stuck at 5 kN, one MotorState lost",
               "stuck@CORNER_ClampForce:start=398,value=5000; drop@CORNER_MotorState:start=42,count=1",
               "gradient check -> FAULT; the stuck value fails every stiffness check of a "
               "recovery run, so it never completes; latched at the 2nd failed check"),
    Experiment("unrelated frames, 5.4x bus load", "seed=7; babble@CORNER_ClampForce:id=0x7F0,n=9,dlc=8,max=100000,s=10",
               "no effect: lockstep voltages identical to the fault-free run"),
)


def target_frame(plan: FaultPlan) -> tuple[str, int]:
    """The contract frame a plan's first fault targets and its injection cycle.

    Babble that injects a contract identifier targets that frame; other babble the
    frame that triggers it.
    """
    fault = plan.faults[0]
    by_id = load_contract().by_id()
    ids = set(fault.frame_ids)
    if fault.kind == "babble" and int(fault.param("id")) in by_id:  # type: ignore[call-overload]
        ids = {int(fault.param("id"))}  # type: ignore[call-overload]
    if len(ids) != 1 or next(iter(ids)) not in by_id:
        raise InputError(
            f"--fault {plan.text!r}: the first fault must name exactly one frame of the DBC "
            "(e.g. drop@CORNER_ClampForce) so that its reaction can be measured"
        )
    layout = by_id[next(iter(ids))]
    period_cycles = max(1, layout.cycle_time_ms // TASK_PERIOD_MS)
    return layout.name, fault.start * period_cycles


def run_experiment(
    spec: str,
    cycles: int = RUN_CYCLES,
    nominal: LoopTrace | None = None,
    loop: FaultLoop | None = None,
) -> tuple[Reaction, LoopTrace, LoopTrace]:
    """Run ``spec`` and the fault-free loop; the reaction and both traces.

    ``nominal`` (the fault-free trace) must come from ``loop`` (same parameters and
    controller); both are made here when not given.
    """
    plan = parse_fault_spec(spec)
    frame, k0 = target_frame(plan)
    if not 0 <= k0 < cycles:
        raise InputError(f"--fault {spec!r}: injection cycle {k0} outside the run (0..{cycles - 1})")
    loop = loop if loop is not None else FaultLoop(None)
    if nominal is None:
        nominal = loop.run(cycles)
    trace = loop.with_plan(plan).run(cycles)
    return measure_reaction(spec, frame, k0, trace, nominal), trace, nominal


def run_all(
    experiments: tuple[Experiment, ...] = EXPERIMENTS,
    cycles: int = RUN_CYCLES,
    progress: Callable[[int, int, str], None] | None = None,
) -> list[tuple[Experiment, Reaction, bool]]:
    """Every experiment; the bool says whether the voltage sequence equals the nominal one."""
    loop = FaultLoop(None)
    nominal = loop.run(cycles)
    out = []
    for i, exp in enumerate(experiments):
        reaction, trace, _ = run_experiment(exp.spec, cycles, nominal, loop)
        same = bool((trace.ecu_voltage_raw == nominal.ecu_voltage_raw).all())
        out.append((exp, reaction, same))
        if progress is not None:
            progress(i + 1, len(experiments), exp.name)
    return out


def _cyc(value: int | None) -> str:
    return "-" if value is None else str(value)


def markdown_table(rows: list[tuple[Experiment, Reaction, bool]]) -> str:
    """The reaction table of docs/reliability.md."""
    lines = [
        "| fault | frames affected | detected after | safe state after | reported (ECU_Status) after "
        "| degraded after | recovered after | max force deviation | cycles on a wrong force "
        "| drive while the ECU says 0 | ECU drives, corner applies 0 | design promise | reproduce |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for exp, r, _same in rows:
        lines.append(
            f"| {exp.name} | {r.frames_affected} | {_cyc(r.detect_cycles)} | {_cyc(r.reaction_cycles)} "
            f"| {_cyc(r.reported_cycles)} | {_cyc(r.degraded_cycles)} | {_cyc(r.recovered_cycles)} "
            f"| {r.max_force_dev_n:.0f} N | {r.belief_error_cycles} | {r.unwanted_drive_cycles} "
            f"| {r.lost_drive_cycles} | {exp.expect} "
            f"| `emb-hil faults loop --fault \"{exp.spec}\"` |"
        )
    return "\n".join(lines)
