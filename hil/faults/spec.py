"""The ``--fault SPEC`` grammar: what to break, on which frames, when, how often.

Grammar (whitespace around separators is ignored, keys and kinds are case-insensitive)::

    SPEC   := ITEM (';' ITEM)*
    ITEM   := 'seed=' INT                       # seed of the whole plan (default 0)
            | KIND ['@' FRAMES] [':' PARAM (',' PARAM)*]
    FRAMES := FRAME ('+' FRAME)*                # omitted: every frame id
    FRAME  := 0x0B0 | 176 | CORNER_ClampForce   # hex, decimal or a frame name of the DBC
    PARAM  := KEY '=' VALUE

Common keys (every kind):
    start=N   first affected frame: the N-th (0-based) frame that matches FRAMES and
              passes through in the fault's direction (default 0)
    count=M   the fault is active for M matching frames from ``start`` (default: for ever)
    every=P   with count=M (M < P): the window of M frames repeats every P matching frames
              (intermittent faults: ``start=401,count=3,every=10``)
    dir=tx|rx wrap the node's transmitted (default) or received frames

Kinds and their own keys:
    drop      p=PROB (0..1, default 1) chance that a drop event starts at a frame;
              burst=L (default 1) frames dropped per event
    delay     ms=D (default 0) fixed delay, jitter=J (default 0) extra uniform delay in
              [0, J] ms; frames whose due times cross are delivered out of order
    flip      bits=K (default 1) distinct random bit positions flipped per affected
              frame, or pos=B1+B2+.. fixed positions (bit b = byte b//8, bit b%8, LSB 0);
              p=PROB (default 1) chance that a frame is corrupted. The CRC is NOT
              recomputed: this is a corruption on the wire.
    counter   mode=freeze|repeat|skip. freeze: the alive counter (low nibble of byte 1)
              stays at its first affected value and the CRC is recomputed (a sender
              whose counter is stuck); repeat: the first affected frame is sent again,
              byte for byte, in place of every later one (stale data); skip: the
              counter jumps by=K (default 2) ahead on each affected frame, CRC recomputed
    babble    id=ID (default 0x000, the highest priority), n=N (default 10) frames sent
              after every frame through the wrapper, dlc=D (default 8), max=M (default
              10000) frames in total, s=T (default 10) seconds from the first babble
              frame; random payload. Bounded in count and time by construction.
    stuck     byte=B (default 2), len=L (default 2) little-endian unsigned field held
              at value=V (default: the field's value in the first affected frame);
              shift=S (default 0), width=W (default the rest of the field): hold only
              bits S..S+W-1 of it (a 4-bit status in the high nibble of byte 1:
              byte=1,len=1,shift=4,width=4); CRC recomputed (a sensor that reads a
              constant; E2E cannot see it)

Example: ``seed=7; drop@CORNER_ClampForce:start=500,count=5; flip@0x0A0:p=0.01,bits=3``

Every parse error raises :class:`firmware_model.errors.InputError` with one line
naming the offending part of the SPEC.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field

from firmware_model.com_contract import frame_ids
from firmware_model.errors import InputError

COMMON_KEYS = ("start", "count", "every", "dir")

#: per kind: its own keys and their defaults (None: no default / derived).
KIND_KEYS: Mapping[str, Mapping[str, object]] = {
    "drop": {"p": 1.0, "burst": 1},
    "delay": {"ms": 0.0, "jitter": 0.0},
    "flip": {"bits": 1, "pos": None, "p": 1.0},
    "counter": {"mode": "freeze", "by": 2},
    "babble": {"id": 0x000, "n": 10, "dlc": 8, "max": 10_000, "s": 10.0},
    "stuck": {"byte": 2, "len": 2, "value": None, "shift": 0, "width": None},
}

COUNTER_MODES = ("freeze", "repeat", "skip")
DIRECTIONS = ("tx", "rx")
MAX_STD_ID = 0x7FF


#: per node role, the salt of its fault streams: a SPEC draws the same decisions in the
#: one-process loop (`emb-hil faults loop`) and in `emb-hil run`. Other nodes (benchmark
#: plugins) draw with salt 0.
ROLE_SALT: dict[str, int] = {"plant": 1, "ecu": 2, "vcu": 3}

@dataclass(frozen=True)
class FaultSpec:
    """One fault: its kind, the frame ids it matches (empty: all) and its parameters.

    ``start`` and ``count`` are in matching frames (see the module docstring);
    ``count`` None means active for ever after ``start``.
    """

    kind: str
    frame_ids: frozenset[int] = frozenset()
    start: int = 0
    count: int | None = None
    direction: str = "tx"
    params: tuple[tuple[str, object], ...] = ()
    every: int | None = None  # the window of ``count`` frames repeats every ``every``

    def param(self, key: str) -> object:
        """The value of ``key`` (given or the kind's default)."""
        return dict(self.params).get(key, KIND_KEYS[self.kind][key])

    def matches(self, arbitration_id: int) -> bool:
        return not self.frame_ids or arbitration_id in self.frame_ids

    def active_at(self, index: int) -> bool:
        """True when the ``index``-th matching frame lies in the fault's window."""
        if index < self.start:
            return False
        if self.every is not None:
            return (index - self.start) % self.every < (self.count or 0)
        return self.count is None or index < self.start + self.count

    def describe(self) -> str:
        """The canonical SPEC text of this fault (parses back to an equal FaultSpec)."""
        text = self.kind
        if self.frame_ids:
            text += "@" + "+".join(f"0x{i:03X}" for i in sorted(self.frame_ids))
        parts = []
        if self.start:
            parts.append(f"start={self.start}")
        if self.count is not None:
            parts.append(f"count={self.count}")
        if self.every is not None:
            parts.append(f"every={self.every}")
        if self.direction != "tx":
            parts.append(f"dir={self.direction}")
        for key, value in self.params:
            if key == "pos":
                parts.append("pos=" + "+".join(str(b) for b in value))  # type: ignore[union-attr]
            elif key == "id":
                parts.append(f"id=0x{value:03X}")
            else:
                parts.append(f"{key}={value}")
        return text + (":" + ",".join(parts) if parts else "")


@dataclass(frozen=True)
class FaultPlan:
    """All faults of a run and the seed that makes their random choices reproducible."""

    faults: tuple[FaultSpec, ...] = ()
    seed: int = 0
    text: str = field(default="", compare=False)

    def describe(self) -> str:
        return "; ".join([f"seed={self.seed}"] + [f.describe() for f in self.faults])


def _err(spec: str, what: str) -> InputError:
    return InputError(f"--fault {spec!r}: {what}")


def parse_frame_id(token: str, spec: str) -> int:
    """A frame id from hex (0x0B0), decimal (176) or a contract frame name."""
    tok = token.strip()
    if not tok:
        raise _err(spec, "empty frame id")
    known = frame_ids()
    named = {name.lower(): ident for name, ident in known.items()}.get(tok.lower())
    if named is not None:
        return named
    try:
        value = int(tok, 0)
    except ValueError:
        raise _err(
            spec,
            f"frame {tok!r} is neither a number nor a frame name "
            f"(known: {', '.join(known)})",
        ) from None
    if not 0 <= value <= MAX_STD_ID:
        raise _err(spec, f"frame id {tok!r} outside the 11-bit range 0..0x7FF")
    return value


def _int(value: str, key: str, spec: str, lo: int, hi: int | None = None) -> int:
    try:
        number = int(value, 0)
    except ValueError:
        raise _err(spec, f"{key}={value!r} is not an integer") from None
    if number < lo or (hi is not None and number > hi):
        bound = f"{lo}..{hi}" if hi is not None else f">= {lo}"
        raise _err(spec, f"{key}={value} out of range ({bound})")
    return number


def _float(value: str, key: str, spec: str, lo: float, hi: float | None = None) -> float:
    try:
        number = float(value)
    except ValueError:
        raise _err(spec, f"{key}={value!r} is not a number") from None
    if not math.isfinite(number) or number < lo or (hi is not None and number > hi):
        bound = f"{lo}..{hi}" if hi is not None else f">= {lo}"
        raise _err(spec, f"{key}={value} out of range ({bound})")
    return number


#: numeric kind keys -> (converter, lowest, highest accepted value)
_NUMBER_KEYS: Mapping[str, tuple[Callable[..., object], float, float]] = {
    "p": (_float, 0.0, 1.0),
    "ms": (_float, 0.0, 60_000.0),
    "jitter": (_float, 0.0, 60_000.0),
    "s": (_float, 0.0, 3_600.0),
    "burst": (_int, 1, 1_000_000),
    "bits": (_int, 1, 64),
    "by": (_int, 1, 15),
    "n": (_int, 1, 1_000),
    "dlc": (_int, 0, 8),
    "max": (_int, 1, 10_000_000),
    "byte": (_int, 1, 7),
    "len": (_int, 1, 4),
    "shift": (_int, 0, 31),
    "width": (_int, 1, 32),
    "value": (_int, 0, 2**32 - 1),
}


def _kind_value(key: str, value: str, spec: str) -> object:
    """Convert and range-check one kind-specific parameter."""
    number = _NUMBER_KEYS.get(key)
    if number is not None:
        convert, lo, hi = number
        return convert(value, key, spec, lo, hi)
    if key == "pos":
        positions = tuple(_int(b, key, spec, 0, 63) for b in value.split("+"))
        if len(set(positions)) != len(positions):
            raise _err(spec, f"pos={value} repeats a bit position")
        return positions
    if key == "mode":
        mode = value.lower()
        if mode not in COUNTER_MODES:
            raise _err(spec, f"mode={value!r} unknown (known: {', '.join(COUNTER_MODES)})")
        return mode
    if key == "id":
        return parse_frame_id(value, spec)
    raise AssertionError(f"unhandled key {key}")  # pragma: no cover


def _check_consistency(fault: FaultSpec, spec: str) -> None:
    params = dict(fault.params)
    if fault.kind == "stuck":
        byte = int(fault.param("byte"))  # type: ignore[call-overload]
        length = int(fault.param("len"))  # type: ignore[call-overload]
        if byte + length > 8:
            raise _err(spec, f"stuck field bytes {byte}..{byte + length - 1} beyond byte 7")
        shift = int(fault.param("shift"))  # type: ignore[call-overload]
        width = fault.param("width")
        width = 8 * length - shift if width is None else int(width)  # type: ignore[call-overload]
        if byte == 1 and shift < 4:
            raise _err(spec, "stuck byte=1 needs shift>=4: bits 8..11 are the alive counter "
                             "(use the counter kind)")
        if width < 1 or shift + width > 8 * length:
            raise _err(spec, f"stuck bits {shift}..{shift + width - 1} outside the {length}-byte field")
        value = fault.param("value")
        if value is not None and int(value) >= 1 << width:  # type: ignore[arg-type]
            raise _err(spec, f"value={value} does not fit in {width} bit(s)")
    if fault.kind == "flip" and "pos" in params and "bits" in params:
        raise _err(spec, "flip takes either bits= or pos=, not both")


def parse_fault(item: str, spec: str) -> FaultSpec:
    """Parse one ``KIND[@FRAMES][:PARAMS]`` item."""
    head, _, tail = item.partition(":")
    kind_text, at, frames_text = head.partition("@")
    kind = kind_text.strip().lower()
    if kind not in KIND_KEYS:
        raise _err(spec, f"unknown fault kind {kind_text.strip()!r} (known: {', '.join(KIND_KEYS)})")
    frame_ids: frozenset[int] = frozenset()
    if at:
        frame_ids = frozenset(parse_frame_id(tok, spec) for tok in frames_text.split("+"))
    start, count, every, direction = 0, None, None, "tx"
    params: dict[str, object] = {}
    seen: set[str] = set()
    if tail.strip():
        for part in tail.split(","):
            key, eq, value = part.partition("=")
            key, value = key.strip().lower(), value.strip()
            if not eq or not key or not value:
                raise _err(spec, f"parameter {part.strip()!r} is not KEY=VALUE")
            if key in seen:
                raise _err(spec, f"parameter {key!r} given twice")
            seen.add(key)
            if key == "start":
                start = _int(value, key, spec, 0)
            elif key == "count":
                count = _int(value, key, spec, 1)
            elif key == "every":
                every = _int(value, key, spec, 2)
            elif key == "dir":
                direction = value.lower()
                if direction not in DIRECTIONS:
                    raise _err(spec, f"dir={value!r} unknown (known: tx, rx)")
            elif key in KIND_KEYS[kind]:
                params[key] = _kind_value(key, value, spec)
            else:
                known = ", ".join(list(COMMON_KEYS) + list(KIND_KEYS[kind]))
                raise _err(spec, f"{kind} has no parameter {key!r} (known: {known})")
    if every is not None and (count is None or count >= every):
        raise _err(spec, f"every={every} needs count=M with M < {every}")
    fault = FaultSpec(kind, frame_ids, start, count, direction, tuple(sorted(params.items())), every)
    _check_consistency(fault, spec)
    return fault


def parse_fault_spec(text: str | Iterable[str]) -> FaultPlan:
    """Parse one SPEC string (or several, e.g. repeated ``--fault`` flags) into a plan."""
    texts = [text] if isinstance(text, str) else list(text)
    faults: list[FaultSpec] = []
    seed: int | None = None
    for spec in texts:
        if "\n" in spec or "\r" in spec:
            raise _err(spec.replace("\n", " ").replace("\r", " "), "line breaks are not allowed")
        items = [item.strip() for item in spec.split(";")]
        if not any(items):
            raise _err(spec, "empty fault specification")
        for item in items:
            if not item:
                raise _err(spec, "empty item between ';'")
            key, eq, value = item.partition("=")
            if eq and key.strip().lower() == "seed" and "@" not in item and ":" not in item:
                if seed is not None:
                    raise _err(spec, "seed given twice")
                seed = _int(value.strip(), "seed", spec, 0, 2**63 - 1)
                continue
            faults.append(parse_fault(item, spec))
    if not faults:
        raise _err("; ".join(texts), "no fault given (only a seed)")
    return FaultPlan(tuple(faults), 0 if seed is None else seed, text="; ".join(texts))
