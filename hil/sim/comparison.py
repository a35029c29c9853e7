"""Controllers side by side: every controller on every scenario and plant, against the bound.

One row per (controller, scenario, plant variant): the run's tracking metrics
(hil.sim.metrics: IAE, overshoot, rise, settling, steady-state error), the IAE bound of
that scenario on that plant (hil.sim.bound) and IAE / bound, and the voltage ripple at
hold (``hold_ripple_v``). The bound is computed once per (scenario, plant), at the
voltage that reaches the motor: the paper's 20 V, or the supply when it is lower.

Default controllers (``default_controllers``): every entry of
hil.sim.closed_loop.CONTROLLERS, read when called, except the full-ECU tasks (``ecu``,
``ecu-<impl>``): they run the ECU's own controller behind COM, E2E and the state
machine and reproduce its voltages (tests/hil/sim/test_closed_loop.py), so they would
duplicate a row. They can be asked for by name.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass

from hil.scenarios import SCENARIOS, get_scenario
from hil.sim.bound import ASSUMPTIONS, PAPER_VOLTAGE_LIMIT_V, BoundResult, iae_bound
from hil.sim.closed_loop import CONTROLLERS, ClosedLoopResult, make_controller
from hil.sim.metrics import hold_ripple_v, tracking_metrics
from hil.sim.plants import NOMINAL, get_variant, run_on_plant
from plant.params import PlantParams


def is_full_ecu(name: str) -> bool:
    """True for the full-ECU task entries of CONTROLLERS (``ecu``, ``ecu-c``, ...)."""
    return name == "ecu" or name.startswith("ecu-")


def default_controllers() -> list[str]:
    """Every registered controller except the full-ECU tasks (module docstring)."""
    return [name for name in CONTROLLERS if not is_full_ecu(name)]


def default_scenarios() -> list[str]:
    """The five scenarios of hil.scenarios.SCENARIOS."""
    return list(SCENARIOS)


@dataclass(frozen=True)
class CompareRow:
    """One run's figures (units in the names; None: the metric is undefined, e.g. a
    force that never reaches 90 % for the rise time, or a run without a hold)."""

    controller: str
    scenario: str
    plant: str
    iae_n_s: float
    iae_bound_n_s: float
    iae_ratio: float
    overshoot_pct: float
    rise_time_s: float | None
    settling_time_s: float | None
    steady_state_error_n: float
    hold_ripple_v: float | None
    max_abs_voltage_v: float


def row_of(result: ClosedLoopResult, bound: BoundResult, plant: str, settle_from_s: float) -> CompareRow:
    """The row of one run against its scenario's bound."""
    m = tracking_metrics(result.t_s, result.command_n, result.clamp_force_n, result.voltage_v,
                         settle_from_s)
    ratio = m["iae_n_s"] / bound.iae_bound_n_s if bound.iae_bound_n_s > 0 else math.inf
    return CompareRow(result.controller, result.scenario, plant, m["iae_n_s"],
                      bound.iae_bound_n_s, ratio, m["overshoot_pct"], m["rise_time_s"],
                      m["settling_time_s"], m["steady_state_error_n"],
                      hold_ripple_v(result.t_s, result.command_n, result.voltage_v),
                      m["max_abs_voltage_v"])


@dataclass(frozen=True)
class Comparison:
    """The rows (controller-major, then plant, then scenario), the bounds by
    (scenario, plant) and the runs by (controller, scenario, plant)."""

    rows: tuple[CompareRow, ...]
    bounds: dict[tuple[str, str], BoundResult]
    runs: dict[tuple[str, str, str], ClosedLoopResult]
    rate_hz: int


def compare(controllers: Sequence[str], scenarios: Sequence[str], plants: Sequence[str] = (NOMINAL,),
            *, base: PlantParams, params_path: str | None = None, rate_hz: int = 1000,
            progress: Callable[[int, int], None] | None = None) -> Comparison:
    """Run every controller on every scenario and plant; names must be known (InputError
    otherwise, raised before any run). ``base``: the parameter set the variants perturb;
    ``params_path`` its file (for the full-ECU controllers' calibration)."""
    scenario_objs = [get_scenario(s) for s in scenarios]
    variants = [get_variant(p) for p in plants]
    for variant in variants:
        variant.check(base)
    for name in controllers:
        make_controller(name, params_path)  # unknown or unavailable: InputError now
    total = len(scenario_objs) * len(variants) * (1 + len(controllers))
    done = 0
    bounds: dict[tuple[str, str], BoundResult] = {}
    runs: dict[tuple[str, str, str], ClosedLoopResult] = {}
    for variant in variants:
        for scenario in scenario_objs:
            bounds[(scenario.name, variant.name)] = iae_bound(
                scenario, voltage_limit_v=variant.voltage_limit_v(PAPER_VOLTAGE_LIMIT_V),
                corner=variant.corner(base), rate_hz=rate_hz)
            done += 1
            if progress is not None:
                progress(done, total)
            for name in controllers:
                runs[(name, scenario.name, variant.name)] = run_on_plant(
                    scenario, make_controller(name, params_path), variant, base,
                    rate_hz=rate_hz, controller_name=name)
                done += 1
                if progress is not None:
                    progress(done, total)
    rows = tuple(
        row_of(runs[(c, s.name, v.name)], bounds[(s.name, v.name)], v.name, s.settle_from_s)
        for c in controllers for v in variants for s in scenario_objs)
    return Comparison(rows, bounds, runs, rate_hz)


def to_json(comparison: Comparison) -> dict:
    """The rows and the bounds (scalars only) as a JSON-ready document."""
    return {
        "rate_hz": comparison.rate_hz,
        "bound_assumptions": ASSUMPTIONS,
        "bounds": [{**b.summary(), "plant": plant} for (_, plant), b in comparison.bounds.items()],
        "rows": [{k: _finite_or_none(v) for k, v in asdict(r).items()} for r in comparison.rows],
    }


def _finite_or_none(value: object) -> object:
    """JSON has no infinity (IAE / a zero bound): None instead."""
    return None if isinstance(value, float) and not math.isfinite(value) else value


# ------------------------------------------------------------------------- tables
_COLUMNS: tuple[tuple[str, str, Callable[[CompareRow], object], str], ...] = (
    ("controller", "controller", lambda r: r.controller, "s"),
    ("scenario", "scenario", lambda r: r.scenario, "s"),
    ("plant", "plant", lambda r: r.plant, "s"),
    ("IAE [N s]", "iae", lambda r: r.iae_n_s, ".1f"),
    ("bound [N s]", "bound", lambda r: r.iae_bound_n_s, ".1f"),
    ("IAE/bound", "ratio", lambda r: r.iae_ratio, ".3f"),
    ("overshoot [%]", "os", lambda r: r.overshoot_pct, ".2f"),
    ("rise [ms]", "rise", lambda r: None if r.rise_time_s is None else 1e3 * r.rise_time_s, ".0f"),
    ("settling [ms]", "settle",
     lambda r: None if r.settling_time_s is None else 1e3 * r.settling_time_s, ".0f"),
    ("ss error [N]", "sse", lambda r: r.steady_state_error_n, ".1f"),
    ("hold ripple [V p-p]", "ripple", lambda r: r.hold_ripple_v, ".2f"),
)


def _cell(value: object, fmt: str) -> str:
    if value is None:
        return "n/a"
    if isinstance(value, float) and not math.isfinite(value):
        return "inf"
    return format(value, fmt)


def _table(comparison: Comparison) -> tuple[list[str], list[list[str]]]:
    header = [c[0] for c in _COLUMNS]
    body = [[_cell(get(r), fmt) for _, _, get, fmt in _COLUMNS] for r in comparison.rows]
    return header, body


def _bound_lines(comparison: Comparison) -> tuple[list[str], list[list[str]]]:
    header = ["scenario", "plant", "limit [V]", "bound [N s]", "arrivals [s]", "VCU sampling [N s]"]
    body = [[b.scenario, plant, f"{b.voltage_limit_v:g}", f"{b.iae_bound_n_s:.1f}",
             ", ".join(f"{t:.4f}" for t in b.arrival_times_s) or "-",
             f"{b.vcu_sampling_iae_n_s:.1f}"]
            for (_, plant), b in comparison.bounds.items()]
    return header, body


def to_text(comparison: Comparison) -> str:
    """Aligned plain-text tables (the rows, then the bounds) for a terminal."""
    out = []
    for header, body in (_table(comparison), _bound_lines(comparison)):
        widths = [max(len(h), *(len(row[i]) for row in body)) for i, h in enumerate(header)]
        out.append("  ".join(h.ljust(w) for h, w in zip(header, widths)).rstrip())
        out.extend("  ".join(c.rjust(w) if i > 2 else c.ljust(w) for i, (c, w) in
                             enumerate(zip(row, widths))).rstrip() for row in body)
        out.append("")
    out.append(f"bound: {ASSUMPTIONS}")
    return "\n".join(out) + "\n"


def to_markdown(comparison: Comparison) -> str:
    """GitHub-flavoured markdown: the rows, the bounds and the bound's assumptions."""
    out = []
    for title, text_columns, (header, body) in (
            ("Controllers against the full-voltage bound", 3, _table(comparison)),
            ("The bound per scenario", 2, _bound_lines(comparison))):
        out += [f"### {title}", "", "| " + " | ".join(header) + " |",
                "|" + "|".join("---" if i < text_columns else "---:"
                               for i in range(len(header))) + "|"]
        out += ["| " + " | ".join(row) + " |" for row in body]
        out.append("")
    out += [f"Bound: {ASSUMPTIONS}", ""]
    return "\n".join(out)
