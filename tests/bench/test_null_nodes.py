"""Null nodes (bench.nodes.null): the real loop's frames and pacing, with no work."""

from __future__ import annotations

import pytest

from hil.nodes.factory import NODE_FACTORIES, NodeOptions


def _loop(prefix: str, opts: NodeOptions) -> list[tuple[int, int]]:
    """(identifier, length) of every frame of a lockstep loop in one process, in order."""
    nodes = [NODE_FACTORIES[prefix + r](opts) for r in ("plant", "ecu", "vcu")]
    queue = nodes[0].start() + nodes[2].start()
    sent = []
    while queue:
        frame = queue.pop(0)
        sent.append((frame.arbitration_id, len(frame.data)))
        for node in nodes:
            if frame.arbitration_id in node.rx_ids:
                queue += node.on_frame(frame)
        assert len(sent) < 100_000, "the loop does not end"
    return sent


@pytest.mark.parametrize("duration_s", [0.001, 0.009, 0.01, 0.011, 0.2])
def test_null_nodes_send_the_real_loops_frames_in_the_same_order(duration_s):
    opts = NodeOptions("sine", duration_s_override=duration_s)
    real = _loop("", opts)
    assert _loop("null-", opts) == real
    assert sum(1 for ident, _ in real if ident == 0x0A0) == opts.cycles


def test_null_nodes_compute_nothing_their_payloads_are_zeros():
    corner = NODE_FACTORIES["null-plant"](NodeOptions("sine", duration_s_override=0.02))
    assert all(f.data == bytes(len(f.data)) for f in corner.start())
