"""How the processes of a lockstep run wait: a node busy-polls, then blocks
(hil.nodes.base.poll_then_block, NodeRunner, the node's --lockstep-spin flag); the
recorder naps (hil.run.recorder.recorder_recv)."""

from __future__ import annotations

import subprocess
import sys
import threading
from pathlib import Path

import can
from can.interfaces.virtual import VirtualBus

from hil.nodes.base import NodeRunner, poll_then_block
from bench.nodes.echo import EchoNode, measure_round_trips
from hil.run.recorder import recorder_recv

REPO = Path(__file__).resolve().parents[3]


class FakeBus:
    """recv(timeout) on a fake clock: ``arrives_s`` is when the frame is there; each
    poll costs ``poll_cost_s``, a blocking recv waits until the frame or its timeout."""

    def __init__(self, arrives_s: float, poll_cost_s: float = 1e-6) -> None:
        self.t_s = 0.0
        self.arrives_s = arrives_s
        self.poll_cost_s = poll_cost_s
        self.calls: list[float] = []

    def now(self) -> float:
        return self.t_s

    def recv(self, timeout_s: float) -> str | None:
        self.calls.append(timeout_s)
        if timeout_s == 0.0:
            self.t_s += self.poll_cost_s
        elif self.arrives_s > self.t_s:
            self.t_s = min(self.arrives_s, self.t_s + timeout_s)
        return "frame" if self.t_s >= self.arrives_s else None


def test_a_frame_that_comes_while_polling_is_taken_without_blocking():
    bus = FakeBus(arrives_s=50e-6)
    assert poll_then_block(bus.recv, 3e-4, 0.02, bus.now) == "frame"
    assert set(bus.calls) == {0.0} and 40 <= len(bus.calls) <= 60


def test_after_the_spin_it_blocks_once_for_the_timeout():
    bus = FakeBus(arrives_s=5e-3)
    assert poll_then_block(bus.recv, 3e-4, 0.02, bus.now) == "frame"
    assert bus.calls[-1] == 0.02 and bus.calls.count(0.02) == 1
    assert 290 <= bus.calls.count(0.0) <= 310  # 0.3 ms of 1 us polls
    late = FakeBus(arrives_s=1.0)
    assert poll_then_block(late.recv, 3e-4, 0.02, late.now) is None


def test_no_spin_blocks_at_once():
    bus = FakeBus(arrives_s=5e-3)
    assert poll_then_block(bus.recv, 0.0, 0.02, bus.now) == "frame"
    assert bus.calls == [0.02]


def _node_refuses(tmp_path: Path, *flags: str) -> str:
    """The one line an `emb-hil node ecu` given ``flags`` exits 2 with."""
    proc = subprocess.run(
        [sys.executable, "-m", "hil.cli", "node", "ecu", "--channel", str(tmp_path / "m"), *flags],
        cwd=REPO, capture_output=True, text=True, timeout=120)
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(lines) == 1, proc.stderr
    return lines[0]


def test_a_node_given_a_spin_out_of_range_exits_2_with_one_line(tmp_path):
    line = _node_refuses(tmp_path, "--lockstep-spin", "0.5")
    assert "--lockstep-spin 0.5: must be in [0, 0.01] s" in line


class RecordingBus(VirtualBus):
    """python-can's virtual bus, recording the timeout of every recv call and, for the
    calls that returned a frame, that timeout."""

    def __init__(self, channel: str) -> None:
        super().__init__(channel=channel, receive_own_messages=False)
        self.timeouts: list[float | None] = []
        self.got_with: list[float | None] = []

    def recv(self, timeout: float | None = None) -> can.Message | None:
        self.timeouts.append(timeout)
        msg = super().recv(timeout)
        if msg is not None:
            self.got_with.append(timeout)
        return msg


def _echo_through_runner(spin_s: float, name: str) -> tuple[RecordingBus, list[float]]:
    """An echo node's NodeRunner (a thread) answering 20 pings (this thread) with
    ``spin_s``; the interpreter hands the GIL over every 10 us meanwhile, so that the
    pinger can answer while the runner busy-polls (as a process of its own would)."""
    node_bus = RecordingBus(f"wait-{name}")
    pinger = VirtualBus(channel=f"wait-{name}", receive_own_messages=False)
    runner = NodeRunner(EchoNode(), node_bus, max_wall_s=10.0, spin_s=spin_s)
    thread = threading.Thread(target=runner.run, args=("lockstep",))
    interval = sys.getswitchinterval()
    sys.setswitchinterval(1e-5)
    thread.start()
    try:
        rtts = measure_round_trips(pinger, 20)
    finally:
        runner.stop.set()
        thread.join(5)
        sys.setswitchinterval(interval)
        node_bus.shutdown()
        pinger.shutdown()
    assert not thread.is_alive(), "the runner did not stop"
    return node_bus, rtts


def test_a_lockstep_runner_with_a_spin_polls_before_it_blocks():
    bus, rtts = _echo_through_runner(3e-4, "spin")
    assert len(rtts) == 20 and len(bus.got_with) == 20
    assert 0.0 in bus.got_with  # frames taken by a poll (the pinger answers at once)
    assert bus.timeouts[0] == 0.0  # it polls first
    assert any(t == 0.02 for t in bus.timeouts)  # and blocks when a poll of 0.3 ms is over


def test_a_lockstep_runner_without_a_spin_never_polls():
    bus, rtts = _echo_through_runner(0.0, "block")
    assert len(rtts) == 20 and 0.0 not in bus.timeouts and 0.0 not in bus.got_with


def test_the_recorder_naps_when_nothing_waits_and_blocks_without_a_nap():
    bus = RecordingBus("wait-recorder")
    naps: list[float] = []
    try:
        assert recorder_recv(bus, 2e-3, naps.append) is None
        assert bus.timeouts == [0.0] and naps == [2e-3]
        assert recorder_recv(bus, 0.0, naps.append) is None
        assert bus.timeouts[-1] == 0.05 and naps == [2e-3]  # blocked, no nap
    finally:
        bus.shutdown()


def test_lockstep_spin_with_realtime_mode_exits_2_with_one_line(tmp_path):
    line = _node_refuses(tmp_path, "--mode", "realtime", "--lockstep-spin", "0.001")
    assert "--lockstep-spin applies to --mode lockstep only" in line


def test_lockstep_spin_at_a_real_time_priority_exits_2_with_one_line(tmp_path):
    line = _node_refuses(tmp_path, "--rt-priority", "50", "--lockstep-spin", "0.001")
    assert "--lockstep-spin with --rt-priority" in line


def test_a_null_node_refuses_realtime_with_one_line(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "hil.cli", "node", "null-ecu", "--mode", "realtime",
         "--channel", str(tmp_path / "m")], cwd=REPO, capture_output=True, text=True, timeout=120)
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(lines) == 1, proc.stderr
    assert "node null-ecu: --mode realtime not supported (lockstep only)" in lines[0]
