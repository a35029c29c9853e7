"""A bounded babbling node: floods a bus with unrelated frames for load tests.

:class:`Babbler` is a thread that sends ``per_ms`` frames every millisecond (paced by
``time.perf_counter``, catching up in bursts when late) on its own bus, until
``max_frames`` or ``max_s`` is reached or :meth:`stop` is called: bounded in count and
time by construction. Payloads come from a seeded ``numpy`` generator.
"""

from __future__ import annotations

import threading
import time

import can
import numpy as np

from hil.bus.load import frame_bits


def frames_per_ms_for_load(load_fraction: float, dlc: int = 8, bitrate: int = 500_000) -> float:
    """How many worst-case-stuffed frames of ``dlc`` bytes per ms make ``load_fraction``."""
    return load_fraction * bitrate / 1000.0 / frame_bits(dlc)


class Babbler(threading.Thread):
    """Flood ``bus`` with ``arbitration_id`` frames; see the module docstring."""

    def __init__(
        self,
        bus: can.BusABC,
        *,
        arbitration_id: int = 0x7F0,
        per_ms: float = 9.0,
        dlc: int = 8,
        max_frames: int = 200_000,
        max_s: float = 30.0,
        seed: int = 0,
    ) -> None:
        super().__init__(name="babbler", daemon=True)
        if not (0 < per_ms <= 100 and 0 < max_frames <= 10_000_000 and 0 < max_s <= 3600):
            raise ValueError("babbler bounds: 0 < per_ms <= 100, max_frames <= 1e7, max_s <= 3600")
        self.bus = bus
        self.arbitration_id = arbitration_id
        self.per_ms = per_ms
        self.dlc = dlc
        self.max_frames = max_frames
        self.max_s = max_s
        self.rng = np.random.default_rng(seed)
        self.sent = 0
        self.errors = 0
        self._stop_event = threading.Event()

    def stop(self) -> None:
        self._stop_event.set()

    def run(self) -> None:
        t0 = time.perf_counter()
        while not self._stop_event.is_set() and self.sent < self.max_frames:
            elapsed = time.perf_counter() - t0
            if elapsed > self.max_s:
                break
            due = min(self.max_frames, int(elapsed * 1000.0 * self.per_ms) + 1)
            while self.sent < due:
                data = self.rng.integers(0, 256, size=self.dlc, dtype=np.uint8).tobytes()
                try:
                    self.bus.send(can.Message(arbitration_id=self.arbitration_id, data=data,
                                              is_extended_id=False))
                except (can.CanError, OSError):
                    self.errors += 1
                    if self.errors > 100:
                        return
                self.sent += 1
            time.sleep(0.0005)
