"""A property-based safety campaign: seeded random fault plans, every run checked.

:func:`draw_plan` turns (seed, index, cycles) into a random fault plan, a SPEC string of
the ``--fault`` grammar (:mod:`hil.faults.spec`): 1 to 3 faults of every kind (drop,
delay, flip, counter, babble, stuck) and *node silent* (every frame of one sender
dropped from a random cycle, the in-process stand-in for a killed process), on random
frames of the DBC, with random start, count, every, direction and parameters inside the
grammar's ranges. The same (seed, index, cycles) always gives the same string.

Each plan runs in the closed loop of ``emb-hil faults loop`` (:class:`FaultLoop` with its
default 10 kN request, the same cycles) and the trace is checked against the
invariants of :mod:`hil.reliability.invariants`. :func:`run_campaign` spreads the plans
over a bounded pool of worker processes; every :class:`Violation` carries the command
that reproduces its run.
"""

from __future__ import annotations

import math
import multiprocessing
import os
import random
import signal
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np

from firmware_model.com_contract import CONTRACT_FRAMES, load_contract, period_cycles
from firmware_model.errors import InputError
from hil.faults.spec import KIND_KEYS, MAX_STD_ID, parse_fault_spec
from hil.reliability.invariants import (
    EXCLUSIONS,
    INVARIANTS,
    KNOWN_HOLES,
    RUN_COMPLETES,
    Finding,
    check_trace,
    max_overshoot_n,
)
from hil.reliability.loop import FaultLoop
from hil.reliability.report import RUN_CYCLES, target_frame

SILENT = "silent"  # the pseudo-kind: every frame of one sender dropped from a cycle on
PLAN_KINDS = (*KIND_KEYS, SILENT)
MAX_FAULTS = 3
MAX_DRAWS = 100  # redraws until the first fault names one frame inside the run (never hit)
VIOLATIONS_PER_GROUP = 20  # violations kept per invariant and known hole (or none) in a result
MAX_WORKERS = 64
OVERSHOOT_PERCENTILES = {"p50": 50.0, "p90": 90.0, "p99": 99.0, "p99.9": 99.9, "max": 100.0}


@dataclass(frozen=True)
class CampaignPlan:
    """Plan ``index`` of a campaign: its SPEC and the kinds drawn (``silent:NODE``)."""

    index: int
    spec: str
    kinds: tuple[str, ...]


@dataclass(frozen=True)
class Violation:
    """One invariant broken in one run: first cycle, cycles in all, the reproduction."""

    invariant: str
    plan_index: int
    spec: str
    cycles: int  # cycles of the run (the --cycles of the reproduction)
    first_cycle: int  # -1: not tied to a cycle (the run raised)
    n_cycles: int  # cycles in which it is broken
    text: str
    known_hole: str | None = None  # a named open hole of docs/reliability.md

    @property
    def command(self) -> str:
        """The command line that reruns exactly this run."""
        return reproduce_command(self.spec, self.cycles)


@dataclass(frozen=True)
class PlanOutcome:
    """What one run gave: violations, cycles excused by a named exclusion, overshoot."""

    plan: CampaignPlan
    violations: tuple[Violation, ...]
    excluded: tuple[tuple[str, str, int], ...]  # (exclusion, invariant, cycles)
    max_overshoot_n: float  # largest clamp force - request of the run, N
    wall_s: float


@dataclass(frozen=True)
class CampaignResult:
    """A whole campaign: counts per invariant, the first violations, the timing."""

    n_plans: int
    seed: int
    cycles: int
    workers: int
    runs: int
    violations_by_invariant: dict[str, int]  # findings: (run, invariant, known hole or none)
    known_by_invariant: dict[str, dict[str, int]]  # of those, per invariant: per known hole
    excluded_by_rule: dict[str, int]  # runs with cycles excused by a named exclusion
    kinds_drawn: dict[str, int]
    violations: tuple[Violation, ...]  # the first VIOLATIONS_PER_GROUP per invariant and hole
    max_overshoot_n: float
    max_overshoot_spec: str
    wall_s: float
    overshoot_percentiles_n: dict[str, float]  # of the runs' largest force over the request, N

    @property
    def total_violations(self) -> int:
        return sum(self.violations_by_invariant.values())

    @property
    def known_by_hole(self) -> dict[str, int]:
        """Findings per known hole (every hole of the registry, 0 if not hit)."""
        out = {h.name: 0 for h in KNOWN_HOLES}
        for holes in self.known_by_invariant.values():
            for name, n in holes.items():
                out[name] += n
        return out

    @property
    def unknown_violations(self) -> int:
        """Findings no named known hole explains."""
        return self.total_violations - sum(self.known_by_hole.values())

    def to_json(self) -> dict[str, object]:
        return {
            "plans": self.n_plans, "seed": self.seed, "cycles": self.cycles, "workers": self.workers,
            "runs": self.runs, "wall_s": self.wall_s, "plans_per_s": self.runs / max(self.wall_s, 1e-9),
            "violations": self.total_violations, "unexplained_violations": self.unknown_violations,
            "violations_by_invariant": self.violations_by_invariant,
            "known_by_invariant": self.known_by_invariant, "known_by_hole": self.known_by_hole,
            "excluded_by_rule": self.excluded_by_rule, "kinds_drawn": self.kinds_drawn,
            "max_overshoot_n": self.max_overshoot_n, "max_overshoot_spec": self.max_overshoot_spec,
            "overshoot_percentiles_n": self.overshoot_percentiles_n,
            "invariants": {i.name: i.text for i in INVARIANTS},
            "known_holes": {h.name: h.text for h in KNOWN_HOLES},
            "exclusions": {e.name: e.text for e in EXCLUSIONS},
            "first_violations": [{**v.__dict__, "command": v.command} for v in self.violations],
        }


def reproduce_command(spec: str, cycles: int) -> str:
    """``emb-hil faults loop`` with this SPEC and cycles: the same run (same loop,
    request profile and seed). SPEC strings of the grammar hold no ``"``, ``$`` or ``\\``."""
    return f'emb-hil faults loop --fault "{spec}" --cycles {cycles}'


# ---------------------------------------------------------------------- generator


def _window(rng: random.Random, n_frames: int) -> list[str]:
    """count / every of a fault over a frame stream of ``n_frames`` frames (none: for ever)."""
    r = rng.random()
    if r < 0.35:
        return []
    count = max(1, int(math.exp(rng.uniform(0.0, math.log(max(2, n_frames))))))
    if r < 0.75:
        return [f"count={count}"]
    count = rng.randint(1, 20)
    return [f"count={count}", f"every={count + rng.randint(1, 60)}"]


def _probability(rng: random.Random) -> list[str]:
    return [] if rng.random() < 0.5 else [f"p={rng.uniform(0.01, 1.0):.3f}"]


def _kind_params(kind: str, rng: random.Random, dlc: int) -> list[str]:
    """Random kind-specific parameters, inside the grammar's ranges."""
    if kind == "drop":
        return _probability(rng) + ([f"burst={rng.randint(2, 6)}"] if rng.random() < 0.3 else [])
    if kind == "delay":
        out = [f"ms={rng.uniform(0.0, 40.0):.1f}"] if rng.random() < 0.8 else []
        return out + ([f"jitter={rng.uniform(0.0, 5.0):.1f}"] if rng.random() < 0.4 or not out else [])
    if kind == "flip":
        if rng.random() < 0.25:
            pos = rng.sample(range(8 * dlc), rng.randint(1, 4))
            return ["pos=" + "+".join(map(str, sorted(pos)))] + _probability(rng)
        return [f"bits={rng.choice((1, 1, 2, 3, 4, 6, 8, 16, 32))}"] + _probability(rng)
    if kind == "counter":
        mode = rng.choice(("freeze", "repeat", "skip"))
        return [f"mode={mode}"] + ([f"by={rng.randint(1, 15)}"] if mode == "skip" else [])
    if kind == "babble":
        ids = [layout.frame_id for layout in load_contract().frames]
        ident = rng.choice(ids) if rng.random() < 0.6 else rng.randint(0, MAX_STD_ID)
        return [f"id=0x{ident:03X}", f"n={rng.randint(1, 5)}", f"dlc={rng.choice((dlc, rng.randint(0, 8)))}",
                f"max={rng.randint(1, 3000)}", f"s={rng.uniform(0.005, 0.7):.3f}"]
    # stuck: a field of 1..4 bytes from byte 1..7 (byte 1 from bit 4: the counter is not a field)
    byte = rng.randint(1, max(1, dlc - 1)) if rng.random() < 0.9 else rng.randint(1, 7)
    length = rng.randint(1, min(4, 8 - byte))
    shift = rng.randint(4, 8 * length - 1) if byte == 1 else (0 if rng.random() < 0.5 else rng.randint(0, 8 * length - 1))
    out = [f"byte={byte}", f"len={length}", f"shift={shift}"]
    width = 8 * length - shift
    if rng.random() < 0.6:
        width = rng.randint(1, width)
        out.append(f"width={width}")
    if rng.random() < 0.6:
        out.append(f"value={rng.randrange(1 << width)}")
    return out


def _start_cycle(rng: random.Random, cycles: int) -> int:
    return 0 if rng.random() < 0.1 else rng.randrange(cycles)


def _silent(rng: random.Random, cycles: int) -> tuple[str, list[str]]:
    """Every frame of one sender dropped from a random cycle on (fastest frame first)."""
    frames = load_contract().frames
    node = rng.choice(sorted({f.sender for f in frames}))
    mine = sorted((f for f in frames if f.sender == node), key=lambda f: (period_cycles(f.name), f.name))
    slowest = max(period_cycles(f.name) for f in mine)
    c = _start_cycle(rng, max(1, cycles - slowest))
    return f"{SILENT}:{node}", [f"drop@{f.name}:start={-(-c // period_cycles(f.name))}" for f in mine]


def _fault(rng: random.Random, cycles: int) -> tuple[str, list[str]]:
    """One random fault: its kind label and its SPEC items."""
    kind = rng.choice(PLAN_KINDS)
    if kind == SILENT:
        return _silent(rng, cycles)
    frame = rng.choice(CONTRACT_FRAMES)
    layout = load_contract().frame(frame)
    period = period_cycles(frame)
    params = [f"start={_start_cycle(rng, cycles) // period}"] + _window(rng, max(1, cycles // period))
    if rng.random() < 0.15:
        params.append("dir=rx")
    params += _kind_params(kind, rng, layout.dlc)
    return kind, [f"{kind}@{frame}:" + ",".join(params)]


def _reproducible(spec: str, cycles: int) -> bool:
    """True when `emb-hil faults loop` accepts the SPEC for this many cycles."""
    try:
        _frame, k0 = target_frame(parse_fault_spec(spec))
    except InputError:
        return False
    return 0 <= k0 < cycles


def draw_plan(seed: int, index: int, cycles: int = RUN_CYCLES) -> CampaignPlan:
    """Plan ``index`` of campaign ``seed`` for runs of ``cycles`` cycles (pure)."""
    rng = random.Random(f"emb-hil campaign {seed} {index} {cycles}")  # str seed: stable everywhere
    for _ in range(MAX_DRAWS):
        drawn = [_fault(rng, cycles) for _ in range(rng.randint(1, MAX_FAULTS))]
        items = [item for _kind, its in drawn for item in its]
        spec = "; ".join([f"seed={rng.randrange(2**31)}"] + items)
        if _reproducible(spec, cycles):
            return CampaignPlan(index, spec, tuple(kind for kind, _ in drawn))
    raise AssertionError(f"no reproducible plan in {MAX_DRAWS} draws")  # pragma: no cover


def draw_plans(seed: int, n_plans: int, cycles: int = RUN_CYCLES) -> Iterator[CampaignPlan]:
    return (draw_plan(seed, i, cycles) for i in range(n_plans))


# ---------------------------------------------------------------------- runner

_LOOP: FaultLoop | None = None  # one per worker process: parameters and tables loaded once


def _loop() -> FaultLoop:
    global _LOOP
    if _LOOP is None:
        _LOOP = FaultLoop(None)
    return _LOOP


def _worker_init() -> None:
    """A worker leaves SIGINT to the parent (it terminates the pool) and dies on SIGTERM."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    _loop()


def run_plan(plan: CampaignPlan, cycles: int) -> PlanOutcome:
    """Run one plan in the loop of `emb-hil faults loop` and check every invariant."""
    t0 = time.perf_counter()

    def violation(f: Finding) -> Violation:
        return Violation(f.invariant, plan.index, plan.spec, cycles, f.first_cycle, f.n_cycles, f.text,
                         f.known_hole)

    try:
        trace = _loop().with_plan(plan.spec).run(cycles)
        findings, excluded = check_trace(trace, parse_fault_spec(plan.spec))
        overshoot = max_overshoot_n(trace)
    except Exception as err:  # noqa: BLE001 - invariant (f): any exception is a finding
        findings = [Finding(RUN_COMPLETES, -1, 1, f"{type(err).__name__}: {err}")]
        excluded, overshoot = [], float("nan")
    return PlanOutcome(plan, tuple(violation(f) for f in findings), tuple(excluded), overshoot,
                       time.perf_counter() - t0)


def _run_indexed(job: tuple[int, int, int]) -> PlanOutcome:
    seed, index, cycles = job
    return run_plan(draw_plan(seed, index, cycles), cycles)


def _outcomes(seed: int, n_plans: int, cycles: int, workers: int) -> Iterator[PlanOutcome]:
    jobs = [(seed, i, cycles) for i in range(n_plans)]
    if workers <= 1:
        yield from map(_run_indexed, jobs)
        return
    methods = multiprocessing.get_all_start_methods()
    ctx = multiprocessing.get_context("fork" if "fork" in methods else "spawn")
    with ctx.Pool(workers, initializer=_worker_init) as pool:
        yield from pool.imap_unordered(_run_indexed, jobs, chunksize=max(1, min(8, n_plans // (8 * workers))))


def run_campaign(
    n_plans: int,
    seed: int,
    cycles: int = RUN_CYCLES,
    workers: int = 1,
    progress: Callable[[int, int, int], None] | None = None,
) -> CampaignResult:
    """Draw and run ``n_plans`` plans of campaign ``seed`` on ``workers`` processes (1: in
    this process; at most the CPUs and the plans); ``progress(done, total, violations)``
    after each run."""
    if n_plans < 1 or cycles < 1 or not 1 <= workers <= MAX_WORKERS:
        raise InputError(f"run_campaign: plans {n_plans}, cycles {cycles}, workers {workers} out of range")
    t0 = time.perf_counter()
    workers = min(workers, n_plans, os.cpu_count() or 1)
    by_inv = {i.name: 0 for i in INVARIANTS}
    known: dict[str, dict[str, int]] = {i.name: {} for i in INVARIANTS}
    excl = {e.name: 0 for e in EXCLUSIONS}
    kinds = dict.fromkeys(PLAN_KINDS, 0)
    kept: list[Violation] = []
    worst = (-math.inf, "")
    overshoots: list[float] = []
    for done, out in enumerate(_outcomes(seed, n_plans, cycles, workers), 1):
        for kind in out.plan.kinds:
            kinds[kind.split(":")[0]] += 1
        for v in out.violations:
            by_inv[v.invariant] += 1
            if v.known_hole is not None:
                known[v.invariant][v.known_hole] = known[v.invariant].get(v.known_hole, 0) + 1
            kept.append(v)
        for rule in {rule for rule, _inv, _n in out.excluded}:
            excl[rule] += 1
        overshoots.append(out.max_overshoot_n)
        if out.max_overshoot_n > worst[0]:
            worst = (out.max_overshoot_n, out.plan.spec)
        if progress is not None:
            progress(done, n_plans, sum(by_inv.values()))
    kept.sort(key=lambda v: (v.plan_index, v.invariant))
    per_group: dict[tuple[str, str | None], int] = {}
    first: list[Violation] = []
    for v in kept:  # the first ones of each (invariant, known hole or none)
        group = (v.invariant, v.known_hole)
        per_group[group] = per_group.get(group, 0) + 1
        if per_group[group] <= VIOLATIONS_PER_GROUP:
            first.append(v)
    finite = [x for x in overshoots if math.isfinite(x)] or [math.nan]
    percentiles = dict(zip(OVERSHOOT_PERCENTILES, (float(x) for x in np.percentile(finite, list(OVERSHOOT_PERCENTILES.values())))))
    return CampaignResult(n_plans, seed, cycles, workers, n_plans, by_inv, known, excl, kinds,
                          tuple(first), worst[0], worst[1], time.perf_counter() - t0, percentiles)


__all__ = ["PLAN_KINDS", "SILENT", "CampaignPlan", "CampaignResult", "PlanOutcome", "Violation", "draw_plan",
           "draw_plans", "reproduce_command", "run_campaign", "run_plan"]
