"""The fault engine: per-frame fault decisions of a :class:`hil.faults.spec.FaultPlan`.

:class:`FaultEngine` applies the faults of one direction of a plan to a stream of
frames: it drops, delays, corrupts, re-sequences, freezes or floods them and says when
each frame is due (s, on the caller's clock). It does no I/O and reads no clock: the
python-can wrapper around it is :class:`hil.faults.injector.FaultInjectingBus`.

Reproducibility: every fault draws from its own ``numpy.random.Generator`` seeded with
``(plan.seed, salt, direction, fault index)``; the sequence of decisions depends only on
the seed and on the order of the frames, never on wall time.

Every decision is recorded as a :class:`FaultEvent` (at most :data:`MAX_EVENTS` kept)
and counted in :meth:`FaultEngine.stats`, so a run can report what was injected and
when.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import can
import numpy as np

from hil.faults.spec import FaultPlan, FaultSpec

#: ``reprotect(arbitration_id, data) -> data`` recomputes the E2E CRC of a frame whose
#: payload or counter a fault changed on purpose (a sender-side fault, not a wire one).
Reprotect = Callable[[int, bytes], bytes]

COUNTER_BYTE = 1  # the alive counter is the low nibble of byte 1 (AUTOSAR E2E P2 layout)
COUNTER_MASK = 0x0F
MAX_EVENTS = 100_000  # events kept in memory; counts keep going beyond


def default_reprotect(dbc_path: str | None = None) -> Reprotect:
    """Recompute the E2E profile-2 CRC with the Data IDs of the bus contract (the DBC).

    Frames the contract does not know are returned unchanged (no E2E to redo).
    """
    from firmware_model.com_contract import load_contract  # noqa: PLC0415
    from firmware_model.e2e import p02_crc  # noqa: PLC0415

    layouts = load_contract(dbc_path).by_id()

    def reprotect(arbitration_id: int, data: bytes) -> bytes:
        layout = layouts.get(arbitration_id)
        if layout is None or len(data) != layout.dlc:
            return data
        out = bytearray(data)
        out[0] = p02_crc(out, layout.data_id_list)
        return bytes(out)

    return reprotect


@dataclass(frozen=True)
class FaultEvent:
    """One injected fault decision.

    ``frame_index``: index of the frame among those matching the fault (0-based);
    ``time_s``: the bus clock when it happened; ``action``: drop, delay, flip, freeze,
    repeat, skip, babble, stuck; ``detail``: e.g. flipped bit positions or delay in ms.
    """

    fault_index: int
    kind: str
    action: str
    arbitration_id: int
    frame_index: int
    time_s: float
    detail: str = ""


def _with_data(msg: can.Message, data: bytes | bytearray) -> can.Message:
    return can.Message(
        timestamp=msg.timestamp,
        arbitration_id=msg.arbitration_id,
        is_extended_id=msg.is_extended_id,
        is_remote_frame=msg.is_remote_frame,
        is_error_frame=msg.is_error_frame,
        channel=msg.channel,
        dlc=len(data),
        data=bytes(data),
        is_fd=msg.is_fd,
        is_rx=msg.is_rx,
        bitrate_switch=msg.bitrate_switch,
        error_state_indicator=msg.error_state_indicator,
    )


class _FaultState:
    """The mutable state of one fault: its generator, its frame index, its memory."""

    def __init__(self, index: int, spec: FaultSpec, rng: np.random.Generator) -> None:
        self.index = index
        self.spec = spec
        self.rng = rng
        self.matched = 0  # matching frames seen
        self.affected = 0  # frames this fault changed, dropped, delayed or followed
        self.burst_left = 0
        self.memory: object = None  # frozen counter, repeated frame, held field value
        self.skips = 0
        self.babble_sent = 0
        self.babble_t0: float | None = None


@dataclass
class _Item:
    due_s: float
    msg: can.Message
    injected: bool = False  # babble frames skip the later faults


class FaultEngine:
    """Applies the faults of one direction of a plan to a stream of frames.

    ``process(msg, now_s)`` returns the frames to deliver with their due times: none
    (dropped), one (passed, changed or delayed) or more (babble). Pure apart from its
    own state; no I/O, no clock of its own.
    """

    def __init__(
        self,
        plan: FaultPlan,
        direction: str = "tx",
        *,
        salt: int = 0,
        reprotect: Reprotect | None = None,
    ) -> None:
        dir_code = 0 if direction == "tx" else 1
        self.direction = direction
        self._states = [
            _FaultState(i, spec, np.random.default_rng([plan.seed, salt, dir_code, i]))
            for i, spec in enumerate(plan.faults)
            if spec.direction == direction
        ]
        needs = any(
            s.spec.kind == "stuck" or (s.spec.kind == "counter" and s.spec.param("mode") != "repeat")
            for s in self._states
        )
        self._reprotect = reprotect if reprotect is not None else (default_reprotect() if needs else None)
        self.events: list[FaultEvent] = []
        self.event_count = 0

    @property
    def active(self) -> bool:
        return bool(self._states)

    def _event(self, st: _FaultState, action: str, msg: can.Message, idx: int, now_s: float, detail: str = "") -> None:
        self.event_count += 1
        if len(self.events) < MAX_EVENTS:
            self.events.append(FaultEvent(st.index, st.spec.kind, action, msg.arbitration_id, idx, now_s, detail))

    def process(self, msg: can.Message, now_s: float) -> list[tuple[float, can.Message]]:
        items = [_Item(now_s, msg)]
        for st in self._states:
            out: list[_Item] = []
            for item in items:
                if item.injected or not st.spec.matches(item.msg.arbitration_id):
                    out.append(item)
                    continue
                idx = st.matched
                st.matched += 1
                if not st.spec.active_at(idx):
                    out.append(item)
                    continue
                out.extend(self._apply(st, item, idx, now_s))
            items = out
        return [(item.due_s, item.msg) for item in items]

    # -- one handler per kind (a registry, see _HANDLERS) --------------------------------

    def _apply(self, st: _FaultState, item: _Item, idx: int, now_s: float) -> list[_Item]:
        return _HANDLERS[st.spec.kind](self, st, item, idx, now_s)

    def _drop(self, st: _FaultState, item: _Item, idx: int, now_s: float) -> list[_Item]:
        if st.burst_left > 0:
            st.burst_left -= 1
        elif float(st.rng.random()) < float(st.spec.param("p")):  # type: ignore[arg-type]
            st.burst_left = int(st.spec.param("burst")) - 1  # type: ignore[call-overload]
        else:
            return [item]
        st.affected += 1
        self._event(st, "drop", item.msg, idx, now_s)
        return []

    def _delay(self, st: _FaultState, item: _Item, idx: int, now_s: float) -> list[_Item]:
        delay_ms = float(st.spec.param("ms"))  # type: ignore[arg-type]
        jitter_ms = float(st.spec.param("jitter"))  # type: ignore[arg-type]
        if jitter_ms > 0:
            delay_ms += float(st.rng.uniform(0.0, jitter_ms))
        st.affected += 1
        self._event(st, "delay", item.msg, idx, now_s, f"{delay_ms:.3f} ms")
        return [_Item(item.due_s + delay_ms / 1000.0, item.msg)]

    def _flip(self, st: _FaultState, item: _Item, idx: int, now_s: float) -> list[_Item]:
        data = bytearray(item.msg.data)
        nbits = 8 * len(data)
        if nbits == 0:
            return [item]
        if float(st.rng.random()) >= float(st.spec.param("p")):  # type: ignore[arg-type]
            return [item]
        fixed = st.spec.param("pos")
        if fixed is not None:
            positions = [b for b in fixed if b < nbits]  # type: ignore[attr-defined]
        else:
            k = min(int(st.spec.param("bits")), nbits)  # type: ignore[call-overload]
            positions = sorted(int(b) for b in st.rng.choice(nbits, size=k, replace=False))
        for bit in positions:
            data[bit // 8] ^= 1 << (bit % 8)
        st.affected += 1
        self._event(st, "flip", item.msg, idx, now_s, "+".join(map(str, positions)))
        return [_Item(item.due_s, _with_data(item.msg, data), item.injected)]

    def _protect(self, arbitration_id: int, data: bytearray) -> bytes:
        assert self._reprotect is not None
        return self._reprotect(arbitration_id, bytes(data))

    def _counter(self, st: _FaultState, item: _Item, idx: int, now_s: float) -> list[_Item]:
        mode = st.spec.param("mode")
        data = bytearray(item.msg.data)
        if len(data) <= COUNTER_BYTE:
            return [item]
        st.affected += 1
        if mode == "repeat":
            if st.memory is None:
                st.memory = bytes(data)
                self._event(st, "repeat", item.msg, idx, now_s, "first")
                return [item]
            self._event(st, "repeat", item.msg, idx, now_s)
            return [_Item(item.due_s, _with_data(item.msg, st.memory), item.injected)]  # type: ignore[arg-type]
        counter = data[COUNTER_BYTE] & COUNTER_MASK
        if mode == "freeze":
            if st.memory is None:
                st.memory = counter
            new = int(st.memory)  # type: ignore[call-overload]
        else:  # skip
            if st.memory is None:
                st.memory = counter
            new = (int(st.memory) + st.skips * int(st.spec.param("by"))) % 16  # type: ignore[call-overload]
            st.skips += 1
        data[COUNTER_BYTE] = (data[COUNTER_BYTE] & ~COUNTER_MASK & 0xFF) | new
        self._event(st, str(mode), item.msg, idx, now_s, f"counter {counter}->{new}")
        return [_Item(item.due_s, _with_data(item.msg, self._protect(item.msg.arbitration_id, data)), item.injected)]

    def _stuck(self, st: _FaultState, item: _Item, idx: int, now_s: float) -> list[_Item]:
        byte = int(st.spec.param("byte"))  # type: ignore[call-overload]
        length = int(st.spec.param("len"))  # type: ignore[call-overload]
        shift = int(st.spec.param("shift"))  # type: ignore[call-overload]
        width = st.spec.param("width")
        width = 8 * length - shift if width is None else int(width)  # type: ignore[call-overload]
        mask = ((1 << width) - 1) << shift
        data = bytearray(item.msg.data)
        if len(data) < byte + length:
            return [item]
        field = int.from_bytes(data[byte : byte + length], "little")
        if st.memory is None:
            given = st.spec.param("value")
            st.memory = (field & mask) >> shift if given is None else given
        value = int(st.memory)  # type: ignore[call-overload]
        field = (field & ~mask) | (value << shift)
        data[byte : byte + length] = field.to_bytes(length, "little")
        st.affected += 1
        self._event(st, "stuck", item.msg, idx, now_s, str(value))
        return [_Item(item.due_s, _with_data(item.msg, self._protect(item.msg.arbitration_id, data)), item.injected)]

    def _babble(self, st: _FaultState, item: _Item, idx: int, now_s: float) -> list[_Item]:
        out = [item]
        if st.babble_t0 is None:
            st.babble_t0 = now_s
        limit_n = int(st.spec.param("max"))  # type: ignore[call-overload]
        limit_s = float(st.spec.param("s"))  # type: ignore[arg-type]
        if now_s - st.babble_t0 > limit_s:
            return out
        ident = int(st.spec.param("id"))  # type: ignore[call-overload]
        dlc = int(st.spec.param("dlc"))  # type: ignore[call-overload]
        for _ in range(int(st.spec.param("n"))):  # type: ignore[call-overload]
            if st.babble_sent >= limit_n:
                break
            payload = st.rng.integers(0, 256, size=dlc, dtype=np.uint8).tobytes()
            out.append(_Item(item.due_s, can.Message(arbitration_id=ident, is_extended_id=False, data=payload), True))
            st.babble_sent += 1
            st.affected += 1
        if len(out) > 1:
            self._event(st, "babble", item.msg, idx, now_s, f"{len(out) - 1} frames")
        return out

    def stats(self) -> list[dict[str, object]]:
        """Per fault: its SPEC text, matching frames seen and frames affected."""
        return [
            {
                "fault": st.spec.describe(),
                "direction": self.direction,
                "matched": st.matched,
                "affected": st.affected,
                **({"babble_frames": st.babble_sent} if st.spec.kind == "babble" else {}),
            }
            for st in self._states
        ]


_HANDLERS: dict[str, Callable[[FaultEngine, _FaultState, _Item, int, float], list[_Item]]] = {
    "drop": FaultEngine._drop,
    "delay": FaultEngine._delay,
    "flip": FaultEngine._flip,
    "counter": FaultEngine._counter,
    "stuck": FaultEngine._stuck,
    "babble": FaultEngine._babble,
}
