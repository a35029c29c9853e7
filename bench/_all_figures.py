"""`emb-hil bench all`: the figures, each next to its baseline.

What lives here: the :class:`Figure` row, the extraction of each target's rows from its
``--json`` output (``_controller``, ``_plant``, ``_hil``, gathered by :func:`figures` in
the order of ``TARGETS``) and the goals they are judged against. Nothing here measures
or renders: bench/_all_run.py runs the targets, bench/_all_markdown.py renders the rows.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from firmware_model.errors import InputError

TARGETS = ("controller", "plant", "hil")
#: the plant's goals (`emb-hil bench plant` prints them; its JSON does not carry them)
PLANT_GOAL_REALTIME = 50.0
PLANT_GOAL_SPEEDUP = 100.0


@dataclass(frozen=True)
class Figure:
    """One row: ``value`` against ``baseline``; ``ratio`` as read ("93x real time")."""

    target: str
    figure: str
    value: str
    baseline: str
    ratio: str
    ratio_value: float | None
    goal: str
    met: bool | None


def get(data: dict, path: str, default=None):
    """``data["a"]["b"]`` for ``"a.b"``; ``default`` where a key is missing."""
    for key in path.split("."):
        if not isinstance(data, dict) or key not in data:
            return default
        data = data[key]
    return data


def _plant(p: dict) -> list[Figure]:
    rows = []
    wall_ms = p["rk4_wall_s_median"] * 1e3
    rtf = p["realtime_factor"]
    rows.append(Figure(
        "plant", f"plant: {p['sim_s']:.1f} s of the Fig. 4 profile in 1 ms advances (RK4)",
        f"{wall_ms:.1f} ms wall", f"{p['sim_s']:.1f} s (real time)", f"{rtf:.0f}x real time",
        rtf, f">= {PLANT_GOAL_REALTIME:.0f}x", rtf >= PLANT_GOAL_REALTIME))
    b = p["ivp_baseline"]
    same = "" if p.get("ivp_baseline_matches_rk4_accuracy", True) else ", less accurate"
    s = p["speedup_vs_ivp"]
    rows.append(Figure(
        "plant", "plant vs solve_ivp at the same accuracy", f"{wall_ms:.1f} ms wall",
        f"LSODA rtol {b['rtol']:.2g}: {b['wall_s']:.2f} s{same}", f"{s:.0f}x faster", s,
        f">= {PLANT_GOAL_SPEEDUP:.0f}x", s >= PLANT_GOAL_SPEEDUP))
    if "speedup_vs_ivp_per_period" in p:
        s = p["speedup_vs_ivp_per_period"]
        rows.append(Figure(
            "plant", "plant vs solve_ivp restarted every 1 ms", f"{wall_ms:.1f} ms wall",
            f"LSODA rtol {p['ivp_per_period_rtol']:.2g}: {p['ivp_per_period_wall_s']:.2f} s"
            + ("" if p.get("ivp_per_period_matches_rk4_accuracy", True) else ", less accurate"),
            f"{s:.0f}x faster", s, "-", None))
    return rows


def _controller(c: dict) -> list[Figure]:
    goal = c.get("goal_integer_us", 5.0)
    s = c["speedup_float_over_integer"]
    return [Figure(
        "controller", "integer fuzzy step (the ECU's controller)",
        f"{c['integer_step_us']:.2f} us", f"float reference: {c['float_reference_us']:.1f} us",
        f"{s:.0f}x faster", s, f"<= {goal:g} us", c["integer_step_us"] <= goal)]


def _ms(x: float) -> str:
    """Milliseconds to three significant digits (a 0.0005 ms jitter is not 0.000)."""
    return f"{x:.3g} ms" if abs(x) < 0.1 else f"{x:.3f} ms"


def _hil(h: dict) -> list[Figure]:
    """Lockstep rows always (KeyError if the JSON lacks them); the floor, the compared
    bus and the realtime rows when the run measured them."""
    rows = []
    ls, rtt = h["lockstep"], h["bare_round_trip"]["median_ms"]
    goal = ls.get("goal_ratio", 1.25)
    r = ls["cycle_ms"] / rtt
    rows.append(Figure(
        "hil", "lockstep cycle, 3 node processes on the default bus (emb-mesh)",
        f"{_ms(ls['cycle_ms'])} ({ls['sim_s_per_wall_s']:.2f} sim s / wall s)",
        f"bare round trip, placed alike: {_ms(rtt)}", f"{r:.2f}x the round trip", r,
        f"<= {goal:g}x", r <= goal))
    floor = ls.get("floor")
    if floor:
        r = floor["cycle_ms"] / rtt
        rows.append(Figure(
            "hil", "the loop's floor: the same loop of null nodes (no work)",
            _ms(floor["cycle_ms"]), f"bare round trip: {_ms(rtt)}",
            f"{r:.2f}x the round trip", r, "-", None))
    remote = get(h, "buses.remote.lockstep.cycle_ms")
    if remote:
        r = remote / ls["cycle_ms"]
        rows.append(Figure(
            "hil", "lockstep cycle, default bus vs python-can-remote", _ms(ls["cycle_ms"]),
            f"python-can-remote: {_ms(remote)}", f"{r:.1f}x faster", r, "-", None))
    if "realtime" in h:
        ecu, ctl = h["realtime"]["ecu"], h["realtime_timer_baseline"]
        goal = h["realtime"].get("goal_p99_ms", 0.2)
        p99, c99 = ecu["jitter_p99_ms"], ctl["jitter_p99_ms"]
        r = p99 / c99 if c99 > 0 else None
        rows.append(Figure(
            "hil", f"realtime ECU task: period jitter p99 ({h['realtime']['duration_s']:.0f} s)",
            _ms(p99), f"control task, no bus: {_ms(c99)}",
            f"{r:.1f}x the control" if r is not None else "-", r, f"<= {goal:g} ms",
            p99 <= goal))
        n, cn = ecu["overruns"], ctl["overruns"]
        r = n / cn if cn else None
        rows.append(Figure(
            "hil", "realtime ECU task: overruns", f"{n} of {ecu['cycles']} cycles",
            f"control task: {cn} of {ctl['cycles']}",
            f"{r:.1f}x the control" if r is not None else "-", r, "0", n == 0))
    return rows


FIGURES: dict[str, Callable[[dict], list[Figure]]] = {
    "controller": _controller, "plant": _plant, "hil": _hil}


def figures(results: dict) -> list[Figure]:
    """The rows of every target, in the order of TARGETS."""
    rows: list[Figure] = []
    for target in TARGETS:
        try:
            rows += FIGURES[target](results["targets"][target]["figures"])
        except (KeyError, TypeError, ZeroDivisionError) as err:
            raise InputError(f"bench {target}: its JSON lacks a figure ({err!r})") from None
    return rows

