"""Playing a log onto a python-can bus with its original timing.

:func:`play` owns the timing invariant: frame ``i`` of loop ``j`` is due at

    ``t_start + (j * loop_period_s + time_s[i]) / speed``

on the ``now`` clock (``time.perf_counter``), where ``time_s`` is the frame's time
since the log's first frame. The pacer waits until that instant (sleep, then spin
for the last :data:`SPIN_S`), calls ``bus.send`` and records the *timing error*
``t_send_call - t_due`` (positive = late). A late frame is sent at once, never
dropped, and the schedule is not shifted (errors do not accumulate).

Pacers are a registry (:data:`PACERS`): ``own`` (the loop above) and
``messagesync`` (python-can's :class:`can.MessageSync`, for comparison on the
same log and bus; its timing error is measured the same way).

Loops are always bounded: ``loops`` (count) and ``max_duration_s`` (wall time), the
first one reached stops the playback. One loop lasts the log's duration plus one
median frame interval, so the first frame of loop ``j+1`` keeps its spacing.
Error frames cannot be sent and are skipped (counted).
"""

from __future__ import annotations

import copy
import statistics
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import can

from hil.timing.clock import Wait, sleep_then_spin
from hil.logs.reader import LoggedFrame

Now = Callable[[], float]
Progress = Callable[[int, int], None]

#: time before a due instant at which the pacer stops sleeping and spins, s (a sleep's
#: wake-up can overshoot by milliseconds on a loaded machine, spinning does not;
#: ``emb-hil replay LOG --into bus --spin-ms MS`` reports the timing error with that spin)
SPIN_S = 2e-3
#: delay from the start call to the first frame's due instant, s
LEAD_S = 5e-3


def to_message(frame: LoggedFrame) -> can.Message:
    """The python-can message that puts ``frame`` back on a bus (no timestamp)."""
    return can.Message(
        arbitration_id=frame.arbitration_id,
        is_extended_id=frame.is_extended_id,
        is_remote_frame=frame.is_remote_frame,
        is_fd=frame.is_fd,
        dlc=frame.dlc if frame.is_remote_frame else len(frame.data),
        data=frame.data if not frame.is_remote_frame else None,
        check=True,
    )


def percentile(values: Sequence[float], q: float) -> float:
    """Nearest-rank percentile ``q`` (0..100) of ``values``; 0.0 when empty."""
    if not values:
        return 0.0
    ordered = sorted(values)
    rank = max(1, -(-int(q * len(ordered)) // 100))
    return ordered[min(rank, len(ordered)) - 1]


@dataclass
class PlaybackResult:
    """What a playback did and how well it kept the log's timing (seconds inside)."""

    pacer: str
    speed: float
    frames_in_log: int
    frames_sent: int = 0
    loops: int = 0
    skipped_error_frames: int = 0
    wall_s: float = 0.0
    errors_s: list[float] = field(default_factory=list)
    due_s: list[float] = field(default_factory=list)
    send_s: list[float] = field(default_factory=list)
    stopped_by: str = "end of log"
    spin_s: float = SPIN_S

    def summary(self) -> dict[str, Any]:
        """JSON-ready figures; timing errors in ms (absolute value for p50/p99/max)."""
        abs_err = [abs(e) for e in self.errors_s]
        return {
            "pacer": self.pacer,
            "spin_ms": self.spin_s * 1e3 if self.pacer == "own" else None,
            "speed": self.speed,
            "frames_in_log": self.frames_in_log,
            "frames_sent": self.frames_sent,
            "loops": self.loops,
            "skipped_error_frames": self.skipped_error_frames,
            "stopped_by": self.stopped_by,
            "wall_s": self.wall_s,
            "timing_error_p50_ms": percentile(abs_err, 50) * 1e3,
            "timing_error_p99_ms": percentile(abs_err, 99) * 1e3,
            "timing_error_max_ms": (max(abs_err) if abs_err else 0.0) * 1e3,
            "early_max_ms": max([0.0, *(-e for e in self.errors_s)]) * 1e3,
            "late_over_1ms": sum(1 for e in self.errors_s if e > 1e-3),
            "send_call_p99_ms": percentile(self.send_s, 99) * 1e3,
        }


def loop_period_s(frames: Sequence[LoggedFrame]) -> float:
    """Duration of one loop: last frame time plus the median positive frame gap."""
    gaps = [b.time_s - a.time_s for a, b in zip(frames, frames[1:]) if b.time_s > a.time_s]
    return frames[-1].time_s + (statistics.median(gaps) if gaps else 1e-3)


@dataclass(frozen=True)
class _Due:
    due_rel_s: float  # seconds after t_start (already divided by speed)
    message: can.Message


def _schedule(
    frames: Sequence[LoggedFrame], speed: float, loops: int, result: PlaybackResult
) -> Iterable[tuple[int, _Due]]:
    sendable = [f for f in frames if not f.is_error_frame]
    result.skipped_error_frames = len(frames) - len(sendable)
    messages = [to_message(f) for f in sendable]
    period = loop_period_s(frames)
    for j in range(loops):
        for frame, message in zip(sendable, messages, strict=True):
            yield j, _Due((j * period + frame.time_s) / speed, message)


def _record_send(
    result: PlaybackResult,
    loop: int,
    due: _Due,
    t_due: float,
    t_call: float,
    t_done: float,
    progress: Progress | None,
    total: int,
) -> None:
    """Record one sent frame: timing error ``t_call - t_due`` and send-call duration
    ``t_done - t_call`` (s, on the ``now`` clock), counts, then report progress."""
    result.errors_s.append(t_call - t_due)
    result.due_s.append(due.due_rel_s)
    result.send_s.append(t_done - t_call)
    result.frames_sent += 1
    result.loops = loop + 1
    if progress is not None:
        progress(result.frames_sent, total)


def _pace_own(
    schedule: Iterable[tuple[int, _Due]],
    bus: can.BusABC,
    result: PlaybackResult,
    now: Now,
    deadline_s: float,
    progress: Progress | None,
    total: int,
    wait: Wait | None = None,
) -> None:
    wait = wait if wait is not None else sleep_then_spin(now, result.spin_s)
    t_start = now() + LEAD_S
    for loop, due in schedule:
        t_due = t_start + due.due_rel_s
        if t_due - t_start > deadline_s:
            result.stopped_by = "max duration"
            return
        wait(t_due)
        t_call = now()
        bus.send(due.message)
        t_done = now()
        _record_send(result, loop, due, t_due, t_call, t_done, progress, total)


def _pace_messagesync(
    schedule: Iterable[tuple[int, _Due]],
    bus: can.BusABC,
    result: PlaybackResult,
    now: Now,
    deadline_s: float,
    progress: Progress | None,
    total: int,
    wait: Wait | None = None,
) -> None:
    del wait  # MessageSync sleeps by itself
    items = list(schedule)
    stamped = []
    for _loop, due in items:
        msg = copy.copy(due.message)  # one message per loop: each gets its own timestamp
        msg.timestamp = due.due_rel_s
        stamped.append(msg)
    t_start: float | None = None
    for (loop, due), msg in zip(items, can.MessageSync(stamped, timestamps=True), strict=True):
        t_call = now()
        if t_start is None:
            t_start = t_call  # MessageSync sends its first frame at once
        t_due = t_start + due.due_rel_s
        if due.due_rel_s > deadline_s:
            result.stopped_by = "max duration"
            return
        bus.send(msg)
        t_done = now()
        _record_send(result, loop, due, t_due, t_call, t_done, progress, total)


#: pacer name -> pacing loop
PACERS: dict[str, Callable[..., None]] = {
    "own": _pace_own,
    "messagesync": _pace_messagesync,
}


def play(
    frames: Sequence[LoggedFrame],
    bus: can.BusABC,
    *,
    speed: float = 1.0,
    loops: int = 1,
    max_duration_s: float = 600.0,
    pacer: str = "own",
    spin_s: float = SPIN_S,
    now: Now = time.perf_counter,
    wait: Wait | None = None,
    progress: Progress | None = None,
) -> PlaybackResult:
    """Send ``frames`` onto ``bus`` with their logged timing, ``loops`` times.

    ``speed``: time scale (2.0 plays twice as fast), > 0. ``loops`` >= 1 and
    ``max_duration_s`` > 0 bound the playback (count and wall time of the schedule).
    ``spin_s``: the own pacer sleeps until ``spin_s`` before a frame is due, then
    spins (>= 0; more spin = less wake-up latency on an idle machine, but a spinning
    process is preempted sooner on an overloaded one).
    ``now``/``wait`` (``wait(deadline)`` blocks until about ``deadline`` on ``now``)
    are injectable for tests; default: perf_counter, sleep then spin.
    Returns the timing errors measured against the schedule of the log.
    """
    if not frames:
        raise ValueError("play: no frames")
    if not speed > 0:
        raise ValueError(f"play: speed must be > 0, got {speed}")
    if loops < 1:
        raise ValueError(f"play: loops must be >= 1, got {loops}")
    if not max_duration_s > 0:
        raise ValueError(f"play: max_duration_s must be > 0, got {max_duration_s}")
    try:
        pace = PACERS[pacer]
    except KeyError:
        raise ValueError(f"play: unknown pacer {pacer!r} (known: {', '.join(PACERS)})") from None
    if not spin_s >= 0:
        raise ValueError(f"play: spin_s must be >= 0, got {spin_s}")
    result = PlaybackResult(pacer=pacer, speed=speed, frames_in_log=len(frames), spin_s=spin_s)
    total = loops * sum(1 for f in frames if not f.is_error_frame)
    t0 = now()
    try:
        pace(_schedule(frames, speed, loops, result), bus, result, now, max_duration_s,
             progress, total, wait)
    finally:
        result.wall_s = now() - t0
    if result.stopped_by != "max duration" and loops > 1:
        result.stopped_by = "loop count"
    return result


def plot_timing(result: PlaybackResult, log: Any, path: str) -> None:
    """PNG: timing error of every sent frame over the schedule, and its distribution."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    err_ms = np.array(result.errors_s) * 1e3
    due = np.array(result.due_s)
    s = result.summary()
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(9, 6.5))
    ax1.plot(due, err_ms, ".", ms=2, label="frame sent (call of bus.send)")
    ax1.axhline(s["timing_error_p99_ms"], color="C3", ls="--",
                label=f"p99 |error| = {s['timing_error_p99_ms']:.3f} ms")
    ax1.set_xlabel("schedule time since first frame (s)")
    ax1.set_ylabel("timing error (ms, + = late)")
    ax1.set_title(f"Playback of {Path(str(log.path)).name}: {result.frames_sent} frames, "
                  f"pacer {result.pacer}, speed {result.speed:g}")
    ax1.grid(True)
    ax1.legend(loc="upper right")
    abs_sorted = np.sort(np.abs(err_ms))
    if abs_sorted.size:
        frac = np.arange(1, abs_sorted.size + 1) / abs_sorted.size
        ax2.semilogx(np.maximum(abs_sorted, 1e-4), frac, label="|timing error| CDF")
    ax2.axvline(max(s["timing_error_p99_ms"], 1e-4), color="C3", ls="--", label="p99")
    ax2.axvline(max(s["timing_error_max_ms"], 1e-4), color="C1", ls=":",
                label=f"max = {s['timing_error_max_ms']:.3f} ms")
    ax2.set_xlabel("|timing error| (ms, log scale; 0 shown at 1e-4)")
    ax2.set_ylabel("fraction of frames")
    ax2.set_title("Distribution of the timing error")
    ax2.grid(True, which="both")
    ax2.legend(loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
