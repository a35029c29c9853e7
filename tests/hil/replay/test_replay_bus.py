"""Playback onto a bus: every frame, in order, on the log's schedule, bounded loops."""

from __future__ import annotations

import json
import subprocess
import sys
import threading
from pathlib import Path

import can
import pytest

from hil.bus.selection import BusSpec, close_bus, open_bus
from hil.bus.server import RemoteBusServer
from hil.logs.reader import LoggedFrame, read_log
from hil.replay.reference_logs import reference_logs
from hil.replay.bus import loop_period_s, percentile, play, plot_timing
from hil.process.supervisor import Supervisor

FIG7 = next(path for entry, path in reference_logs() if entry["file"] == "paper-fig7.asc")
REPO = Path(__file__).resolve().parents[3]


def _frames(n: int, spacing_s: float = 1e-3) -> list[LoggedFrame]:
    return [LoggedFrame(i, i * spacing_s, i * spacing_s, 0x0B0, bytes([i % 256, 0, 0, 0]))
            for i in range(n)]


@pytest.fixture
def virtual_pair():
    channel = f"replay-test-{id(object())}"
    tx = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    rx = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    yield tx, rx
    tx.shutdown()
    rx.shutdown()


def _drain(bus: can.BusABC, timeout_s: float = 0.2, count: int | None = None) -> list[can.Message]:
    """Frames until ``count`` arrived or none came for ``timeout_s``."""
    out = []
    while (count is None or len(out) < count) and (msg := bus.recv(timeout_s)) is not None:
        out.append(msg)
    return out


class FakeClock:
    """now() and wait(deadline): waiting lands ``lateness[i]`` after the i-th deadline."""

    def __init__(self, lateness: list[float]) -> None:
        self.t = 100.0
        self.lateness = lateness
        self.calls = 0

    def now(self) -> float:
        return self.t

    def wait(self, deadline: float) -> None:
        self.t = max(self.t, deadline) + self.lateness[self.calls]
        self.calls += 1


def test_timing_error_is_measured_against_the_schedule_and_does_not_accumulate(
    virtual_pair,
) -> None:
    tx, rx = virtual_pair
    late = [0.0, 0.0, 3.5e-3, 0.0, 0.0, 0.0, 1e-4, 0.0]
    clock = FakeClock(late)
    result = play(_frames(8), tx, now=clock.now, wait=clock.wait)
    # frame 2 is 3.5 ms late; frames 3..5 are due 1, 2, 3 ms after it was due, so
    # they go out at once, late by 2.5, 1.5, 0.5 ms; frame 6 is on schedule again
    expected = [0.0, 0.0, 3.5e-3, 2.5e-3, 1.5e-3, 0.5e-3, 1e-4, 0.0]
    assert result.errors_s == pytest.approx(expected, abs=1e-12)
    s = result.summary()
    assert s["timing_error_max_ms"] == pytest.approx(3.5)
    assert s["late_over_1ms"] == 3
    assert [m.data[0] for m in _drain(rx, 0.05)] == list(range(8))


def test_speed_scales_the_schedule(virtual_pair) -> None:
    tx, _rx = virtual_pair
    clock = FakeClock([0.0] * 6)
    result = play(_frames(6, 2e-3), tx, speed=4.0, now=clock.now, wait=clock.wait)
    assert result.due_s == pytest.approx([i * 0.5e-3 for i in range(6)])


def test_real_playback_sends_every_frame_in_order_never_early(
    virtual_pair, tmp_path: Path
) -> None:
    tx, rx = virtual_pair
    log = read_log(FIG7)
    got: list[can.Message] = []
    reader = threading.Thread(target=lambda: got.extend(_drain(rx, 2.0, len(log.frames))))
    reader.start()
    result = play(log.frames, tx)
    reader.join()
    assert [(m.arbitration_id, bytes(m.data)) for m in got] == [
        (f.arbitration_id, f.data) for f in log.frames
    ]
    assert result.frames_sent == len(log.frames)
    assert min(result.errors_s) >= 0.0  # the pacer never sends before a frame is due
    assert len(result.errors_s) == len(log.frames)
    plot_timing(result, log, str(tmp_path / "timing.png"))
    assert (tmp_path / "timing.png").stat().st_size > 10_000


def test_loop_is_bounded_by_count_and_by_duration(virtual_pair) -> None:
    tx, rx = virtual_pair
    frames = _frames(10)
    result = play(frames, tx, loops=3)
    assert (result.frames_sent, result.loops, result.stopped_by) == (30, 3, "loop count")
    # loop j + 1 starts one median gap after loop j's last frame
    assert result.due_s[10] == pytest.approx(loop_period_s(frames))
    assert len(_drain(rx, 0.05)) == 30
    capped = play(frames, tx, loops=10_000, max_duration_s=0.03)
    assert capped.stopped_by == "max duration"
    assert 0 < capped.frames_sent <= 31  # 30 ms of 1 ms frames (+ the one at 0)


def test_messagesync_pacer_sends_every_loop_unchanged_on_the_same_schedule(virtual_pair) -> None:
    tx, rx = virtual_pair
    frames = _frames(5, 2e-3)
    result = play(frames, tx, loops=2, pacer="messagesync")
    assert (result.frames_sent, result.loops, result.stopped_by) == (10, 2, "loop count")
    period = loop_period_s(frames)
    assert result.due_s == pytest.approx([j * period + f.time_s for j in range(2) for f in frames])
    got = _drain(rx, 0.05)
    assert [(m.arbitration_id, bytes(m.data), m.dlc) for m in got] == [
        (f.arbitration_id, f.data, len(f.data)) for f in frames
    ] * 2


def test_percentile_is_nearest_rank() -> None:
    values = list(range(1, 101))
    assert (percentile(values, 50), percentile(values, 99), percentile(values, 100)) == (50, 99, 100)
    assert percentile([], 99) == 0.0


def _cli(*argv: str, timeout: float = 60) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "hil.cli", *argv], cwd=REPO,
                          capture_output=True, text=True, timeout=timeout)


def test_cli_plays_onto_a_remote_server_that_another_client_listens_to(tmp_path: Path) -> None:
    log = read_log(FIG7)
    with Supervisor(tmp_path) as supervisor, RemoteBusServer(supervisor) as server:
        listener = open_bus(BusSpec("remote", server.url))
        try:
            got: list[can.Message] = []
            reader = threading.Thread(
                target=lambda: got.extend(_drain(listener, 10.0, count=len(log.frames))))
            reader.start()
            done = _cli("replay", str(FIG7), "--into", "bus", "--bus", "remote",
                        "--channel", server.url, "--json", str(tmp_path / "bus.json"))
            reader.join()
        finally:
            close_bus(listener)
    assert done.returncode == 0, done.stderr
    assert [(m.arbitration_id, bytes(m.data)) for m in got] == [
        (f.arbitration_id, f.data) for f in log.frames
    ]
    summary = json.loads((tmp_path / "bus.json").read_text())
    assert summary["frames_sent"] == len(log.frames) and summary["loops"] == 1
    assert 0.0 <= summary["timing_error_p99_ms"] <= summary["timing_error_max_ms"]
    assert "timing error p50" in done.stdout


@pytest.mark.parametrize("bus, shown", [(None, "bus: emb-mesh /"),
                                         ("remote", "bus: remote ws://127.0.0.1:")])
def test_cli_owns_its_bus_when_no_channel_and_loops_bounded(tmp_path: Path, bus, shown) -> None:
    path = tmp_path / "short.log"
    with can.Logger(str(path)) as logger:
        for f in _frames(20):
            logger.on_message_received(can.Message(timestamp=f.time_s, arbitration_id=0x0B0,
                                                   is_extended_id=False, data=f.data))
    done = _cli("replay", str(path), "--into", "bus", "--loop", "--max-loops", "3",
                "--json", str(tmp_path / "loop.json"), *(["--bus", bus] if bus else []))
    assert done.returncode == 0, done.stderr
    summary = json.loads((tmp_path / "loop.json").read_text())
    assert (summary["frames_sent"], summary["loops"], summary["stopped_by"]) == (60, 3, "loop count")
    assert shown in done.stderr  # where others join it
