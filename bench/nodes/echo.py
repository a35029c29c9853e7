"""An echo node: answers every PING frame with a PONG frame carrying the same bytes.

Used to measure the bare round-trip time of a bus between two processes (the
benchmark's baseline): no decoding, no E2E, no model, just receive and send. The
identifiers are outside the DBC (0x7E0 / 0x7E8) and the nodes of a run filter them out.
"""

from __future__ import annotations

import time

from firmware_model.frames import CanFrame

PING_ID = 0x7E0
PONG_ID = 0x7E8


class EchoNode:
    name = "echo"
    rx_ids = (PING_ID,)
    period_s = 1e-3

    def __init__(self) -> None:
        self.echoed = 0

    @property
    def finished(self) -> bool:
        return False

    def start(self) -> list[CanFrame]:
        return []

    def on_frame(self, frame: CanFrame) -> list[CanFrame]:
        if frame.arbitration_id != PING_ID:
            return []
        self.echoed += 1
        return [CanFrame(PONG_ID, frame.data)]

    def tick(self, rx: list[CanFrame]) -> list[CanFrame]:
        out: list[CanFrame] = []
        for frame in rx:
            out += self.on_frame(frame)
        return out

    def stats(self) -> dict:
        return {"echoed": self.echoed}


def measure_round_trips(bus, count: int, timeout_s: float = 1.0,  # noqa: ANN001
                        spin_s: float = 0.0) -> list[float]:
    """Send ``count`` PINGs back to back over ``bus``, each after the previous PONG;
    return the round-trip times in s (a lost PONG ends the measurement early).
    ``spin_s``: busy-poll that long for each answer before blocking, as a lockstep
    node with a CPU of its own does (hil.nodes.base.poll_then_block)."""
    import can

    from hil.nodes.base import poll_then_block

    rtts: list[float] = []
    for i in range(count):
        payload = i.to_bytes(4, "little")
        t0 = time.perf_counter()
        bus.send(can.Message(arbitration_id=PING_ID, data=payload, is_extended_id=False))
        deadline = t0 + timeout_s
        while True:
            msg = poll_then_block(bus.recv, spin_s, max(0.0, deadline - time.perf_counter()))
            if msg is None:
                return rtts
            if msg.arbitration_id == PONG_ID and bytes(msg.data) == payload:
                rtts.append(time.perf_counter() - t0)
                break
    return rtts


def create(_options: object) -> EchoNode:
    """Entry point ``echo`` (group ``emb_hil.nodes``): the node takes no options."""
    return EchoNode()
