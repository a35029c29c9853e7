"""Comparison results of a replay: frames compared, mismatches, the first ones.

A replay produces, per frame identifier, the stream of frames the re-simulated node
sent and the stream the log holds. :func:`compare_streams` compares the two streams
frame by frame, in order (the n-th replayed ``ECU_VoltageCmd`` against the n-th
logged one), so a lost or extra frame shows up where it happens. Two frames *match*
when every signal agrees within its tolerance (default 0: byte-identical payload).

Signals are decoded through the DBC (:mod:`firmware_model.com_contract`): raw
integers by the frame layout, physical values by the signal's factor, choices by
their names. :class:`ReplayReport` carries everything the command prints and writes
as JSON; its exit code is 0 when nothing mismatched and 1 otherwise.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from firmware_model.com_contract import Contract
from firmware_model.frames import FrameLayout

#: how many mismatches are kept with their signals (the count covers all of them)
FIRST_MISMATCHES = 10


@dataclass(frozen=True)
class StreamFrame:
    """One frame of a stream: payload plus where it is (log time, replay cycle)."""

    data: bytes
    time_s: float | None = None
    cycle: int | None = None


@dataclass(frozen=True)
class Mismatch:
    """One compared pair that differs (or a frame only one side has)."""

    kind: str  # "signals" | "missing in replay" | "missing in log"
    frame: str
    arbitration_id: int
    number: int  # 0-based position in that identifier's stream
    time_s: float | None
    cycle: int | None
    differing: tuple[str, ...]
    expected: dict[str, Any] | None
    actual: dict[str, Any] | None

    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "frame": self.frame,
            "id": f"0x{self.arbitration_id:03X}",
            "number": self.number,
            "time_s": self.time_s,
            "cycle": self.cycle,
            "differing": list(self.differing),
            "expected": self.expected,
            "actual": self.actual,
        }

    def describe(self) -> str:
        where = f"t={self.time_s:.6f} s" if self.time_s is not None else "t=?"
        cyc = f" cycle {self.cycle}" if self.cycle is not None else ""
        head = f"{where}{cyc} 0x{self.arbitration_id:03X} {self.frame} #{self.number}"
        if self.kind != "signals":
            return f"{head}: {self.kind}"
        parts = [
            f"{name} expected {_fmt(self.expected, name)} actual {_fmt(self.actual, name)}"
            for name in self.differing
        ]
        return f"{head}: " + "; ".join(parts)


def _fmt(values: Mapping[str, Any] | None, name: str) -> str:
    if values is None or name not in values:
        return "-"
    value = values[name]
    return f"{value:g}" if isinstance(value, float) else str(value)


def decode(layout: FrameLayout, contract: Contract, data: bytes) -> dict[str, Any]:
    """Physical signal values of ``data`` (choices by name); raw hex under ``_data``.

    A payload of the wrong length cannot be decoded: then only ``_data`` is given.
    """
    out: dict[str, Any] = {"_data": data.hex()}
    if len(data) != layout.dlc:
        return out
    raw = layout.unpack(data)
    for sig in layout.signals:
        value = raw[sig.name]
        if sig.choices and value in sig.choices:
            out[sig.name] = sig.choices[value]
        else:
            lsb = contract.scaling(layout.name, sig.name).lsb
            out[sig.name] = value if lsb == 1.0 else round(value * lsb, 9)
    return out


def _raw_or_none(layout: FrameLayout, data: bytes) -> dict[str, int] | None:
    return layout.unpack(data) if len(data) == layout.dlc else None


@dataclass
class StreamStats:
    """Per identifier: frames compared, mismatches, largest signal differences."""

    compared: int = 0
    mismatches: int = 0
    not_compared: int = 0
    max_abs_diff: dict[str, float] = field(default_factory=dict)


def compare_streams(
    layout: FrameLayout,
    contract: Contract,
    expected: Sequence[StreamFrame],
    actual: Sequence[StreamFrame],
    *,
    tolerances_raw: Mapping[str, int] | None = None,
    ignore: Sequence[str] = (),
    log_ended_at_cycle: int | None = None,
) -> tuple[StreamStats, list[Mismatch]]:
    """Compare two frame streams of one identifier, frame by frame, in order.

    ``tolerances_raw``: allowed ``|actual - expected|`` per signal in raw LSBs
    (missing: 0). ``ignore``: signals not compared (e.g. a CRC that follows from the
    others). A replayed frame beyond the end of the log (its cycle is at or after
    ``log_ended_at_cycle``) is counted as not compared, not as a mismatch.
    """
    tol = dict(tolerances_raw or {})
    stats = StreamStats()
    mismatches: list[Mismatch] = []
    exact = not tol and not ignore
    for n in range(max(len(expected), len(actual))):
        exp = expected[n] if n < len(expected) else None
        act = actual[n] if n < len(actual) else None
        if exp is None:
            assert act is not None
            if log_ended_at_cycle is not None and act.cycle is not None \
                    and act.cycle >= log_ended_at_cycle:
                stats.not_compared += 1
                continue
            mismatches.append(_mismatch("missing in log", layout, contract, n, None, act, ()))
            stats.mismatches += 1
            continue
        if act is None:
            mismatches.append(_mismatch("missing in replay", layout, contract, n, exp, None, ()))
            stats.mismatches += 1
            continue
        stats.compared += 1
        if exact and exp.data == act.data:
            continue
        differing = _differing(layout, exp.data, act.data, tol, ignore, stats)
        if differing:
            mismatches.append(_mismatch("signals", layout, contract, n, exp, act, differing))
            stats.mismatches += 1
    return stats, mismatches


def _differing(
    layout: FrameLayout,
    exp: bytes,
    act: bytes,
    tol: Mapping[str, int],
    ignore: Sequence[str],
    stats: StreamStats,
) -> tuple[str, ...]:
    raw_e, raw_a = _raw_or_none(layout, exp), _raw_or_none(layout, act)
    if raw_e is None or raw_a is None:
        return ("_data",) if exp != act else ()
    out = []
    for sig in layout.signals:
        if sig.name in ignore:
            continue
        diff = abs(raw_a[sig.name] - raw_e[sig.name])
        stats.max_abs_diff[sig.name] = max(stats.max_abs_diff.get(sig.name, 0), diff)
        if diff > tol.get(sig.name, 0):
            out.append(sig.name)
    return tuple(out)


def _mismatch(
    kind: str,
    layout: FrameLayout,
    contract: Contract,
    n: int,
    exp: StreamFrame | None,
    act: StreamFrame | None,
    differing: tuple[str, ...],
) -> Mismatch:
    return Mismatch(
        kind=kind,
        frame=layout.name,
        arbitration_id=layout.frame_id,
        number=n,
        time_s=exp.time_s if exp is not None else None,
        cycle=act.cycle if act is not None else (exp.cycle if exp is not None else None),
        differing=differing,
        expected=decode(layout, contract, exp.data) if exp is not None else None,
        actual=decode(layout, contract, act.data) if act is not None else None,
    )


@dataclass(frozen=True)
class SignalSeries:
    """One signal of a compared stream: logged and replayed values (physical)."""

    frame: str
    signal: str
    unit: str
    lsb: float
    time_s: tuple[float, ...]  # simulated time of each compared pair: replay cycle x T
    expected: tuple[float, ...]
    actual: tuple[float, ...]
    tolerance_lsb: int = 0


def signal_series(
    layout: FrameLayout,
    contract: Contract,
    expected: Sequence[StreamFrame],
    actual: Sequence[StreamFrame],
    signal: str,
    period_s: float = 1e-3,
    tolerance_lsb: int = 0,
) -> SignalSeries:
    """``signal`` of every compared (expected, actual) pair, physical values.

    The time axis is simulated time, the replayed frame's cycle times ``period_s``
    (a lockstep log's timestamps are wall-clock times of a faster-than-real-time run).
    """
    scaling = contract.scaling(layout.name, signal)
    t, e, a = [], [], []
    for exp, act in zip(expected, actual, strict=False):
        raw_e, raw_a = _raw_or_none(layout, exp.data), _raw_or_none(layout, act.data)
        if raw_e is None or raw_a is None:
            continue
        cycle = act.cycle if act.cycle is not None else exp.cycle
        t.append(cycle * period_s if cycle is not None else float("nan"))
        e.append(raw_e[signal] * scaling.lsb)
        a.append(raw_a[signal] * scaling.lsb)
    return SignalSeries(layout.name, signal, scaling.unit, scaling.lsb, tuple(t), tuple(e),
                        tuple(a), tolerance_lsb)


def plot_report(report: ReplayReport, path: str | Path) -> None:
    """PNG: per series, logged vs replayed values over log time, and the difference."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    series = [s for s in report.series if s.time_s]
    if not series:
        raise ValueError("plot_report: the replay has no compared series to plot")
    fig, axes = plt.subplots(len(series), 2, figsize=(12, 3.2 * len(series)), squeeze=False)
    verdict = "identical" if report.mismatches == 0 else f"{report.mismatches} mismatches"
    fig.suptitle(f"Replay of {Path(str(report.log.get('path'))).name} into the "
                 f"{report.mode}: {report.frames_compared} frames compared, {verdict}")
    for row, s in zip(axes, series, strict=True):
        t = np.array(s.time_s)
        exp, act = np.array(s.expected), np.array(s.actual)
        unit = f" ({s.unit})" if s.unit else ""
        row[0].plot(t, exp, lw=2.2, label="logged", color="C0")
        row[0].plot(t, act, lw=1.0, ls="--", label="replayed", color="C3")
        row[0].set_title(f"{s.frame}.{s.signal}")
        row[0].set_xlabel("simulated time (s) = cycle x 1 ms")
        row[0].set_ylabel(f"{s.signal}{unit}")
        row[0].grid(True)
        row[0].legend(loc="best")
        diff_lsb = np.rint((act - exp) / s.lsb)
        row[1].plot(t, diff_lsb, ".", ms=3, color="C2", label="difference")
        for sign in (1, -1):
            row[1].axhline(sign * s.tolerance_lsb, color="C3", ls="--", lw=1,
                           label=(f"tolerance +-{s.tolerance_lsb} LSB" if s.tolerance_lsb
                                  else "tolerance 0 (exact)") if sign > 0 else None)
        row[1].legend(loc="best")
        row[1].set_title(f"replayed - logged, {s.signal}")
        row[1].set_xlabel("simulated time (s) = cycle x 1 ms")
        row[1].set_ylabel(f"difference (LSB = {s.lsb:g}{' ' + s.unit if s.unit else ''})")
        row[1].grid(True)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


@dataclass
class ReplayReport:
    """Everything a replay found; :attr:`exit_code` 0 = identical, 1 = mismatch."""

    mode: str
    log: dict[str, Any]
    cycle_rule: str
    cycles: int = 0
    frames_fed: int = 0
    skipped: dict[str, int] = field(default_factory=dict)
    per_frame: dict[str, StreamStats] = field(default_factory=dict)
    mismatch_list: list[Mismatch] = field(default_factory=list)
    tolerances: dict[str, Any] = field(default_factory=dict)
    extra: dict[str, Any] = field(default_factory=dict)
    series: list[SignalSeries] = field(default_factory=list)  # for plots, not JSON

    def add(self, frame_name: str, stats: StreamStats, mismatches: list[Mismatch]) -> None:
        self.per_frame[frame_name] = stats
        self.mismatch_list.extend(mismatches)

    @property
    def frames_compared(self) -> int:
        return sum(s.compared for s in self.per_frame.values())

    @property
    def mismatches(self) -> int:
        return sum(s.mismatches for s in self.per_frame.values())

    @property
    def exit_code(self) -> int:
        return 0 if self.mismatches == 0 else 1

    def first_mismatches(self, n: int = FIRST_MISMATCHES) -> list[Mismatch]:
        """The ``n`` earliest mismatches, by replay cycle then log time."""
        def key(m: Mismatch) -> tuple[float, float]:
            cyc = m.cycle if m.cycle is not None else float("inf")
            t = m.time_s if m.time_s is not None else float("inf")
            return (cyc, t)

        return sorted(self.mismatch_list, key=key)[:n]

    def to_dict(self) -> dict[str, Any]:
        return {
            "mode": self.mode,
            "log": self.log,
            "cycle_rule": self.cycle_rule,
            "cycles": self.cycles,
            "frames_fed": self.frames_fed,
            "frames_compared": self.frames_compared,
            "mismatches": self.mismatches,
            "identical": self.mismatches == 0,
            "skipped": dict(self.skipped),
            "per_frame": {
                name: {
                    "compared": s.compared,
                    "mismatches": s.mismatches,
                    "not_compared": s.not_compared,
                    "max_abs_diff_raw": dict(s.max_abs_diff),
                }
                for name, s in self.per_frame.items()
            },
            "tolerances": self.tolerances,
            "first_mismatches": [m.to_dict() for m in self.first_mismatches()],
            **self.extra,
        }

    def write_json(self, path: str | Path) -> None:
        Path(path).write_text(json.dumps(self.to_dict(), indent=1) + "\n")

    def format_text(self) -> str:
        lines = [
            f"replay {self.log.get('path')} into {self.mode} ({self.log.get('format')}, "
            f"{self.log.get('frames')} frames, {self.cycles} cycles, rule {self.cycle_rule})",
            f"frames fed: {self.frames_fed}; skipped: "
            + (", ".join(f"{k} {v}" for k, v in self.skipped.items() if v) or "none"),
        ]
        for note in self.log.get("notes", []):
            lines.append(f"log note: {note}")
        for name, s in self.per_frame.items():
            extra = f", {s.not_compared} beyond the log's end" if s.not_compared else ""
            lines.append(f"  {name}: {s.compared} compared, {s.mismatches} mismatches{extra}")
        one_sided = sum(1 for m in self.mismatch_list if m.kind != "signals")
        extra = f" ({one_sided} of them frames only one side has)" if one_sided else ""
        lines.append(
            f"frames compared: {self.frames_compared}, mismatches: {self.mismatches}{extra} -> "
            + ("IDENTICAL" if self.mismatches == 0 else "DIFFERENT")
        )
        for m in self.first_mismatches():
            lines.append("  " + m.describe())
        return "\n".join(lines)
