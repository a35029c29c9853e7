"""How a lockstep node waits for its next frame: busy-polling, then blocking
(hil.nodes.base.poll_then_block; the node's --lockstep-spin flag)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from hil.nodes.base import poll_then_block

REPO = Path(__file__).resolve().parents[2]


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


def test_a_node_given_a_spin_out_of_range_exits_2_with_one_line(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "hil.cli", "node", "ecu", "--channel", str(tmp_path / "m"),
         "--lockstep-spin", "0.5"], cwd=REPO, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "--lockstep-spin 0.5: must be in [0, 0.01] s" in lines[0], lines
