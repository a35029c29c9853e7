"""The wire format of ``emb-mesh`` (:mod:`hil.bus.mesh`): records, filters, channel files.

A record is a 16-byte header ``<dIBBBB`` followed by its body:

* send stamp (float64, s of the sender's ``time.monotonic()``; 0 in a hello);
* identifier (uint32) of a frame, or the body length of a hello;
* kind (uint8): 0 a frame, 1 a hello;
* flags (uint8, a frame's): extended 1, remote 2, error 4, FD 8, BRS 16, ESI 32;
* DLC (uint8) and data length in bytes (uint8) of a frame.

A frame's body is its data bytes; a hello's body is the sender's acceptance filters
as JSON, ``{"filters": [{"can_id": .., "can_mask": .., "extended": ..}, ..] | null}``
(python-can's ``can_filters``; null: the sender receives every frame).

The channel is a directory: each node binds ``emb-mesh-<pid>-<n>.sock`` there,
publishes its filters before it joins in the sidecar ``emb-mesh-<pid>-<n>.filters``
(same JSON as a hello), and joins under an ``flock`` on ``.emb-mesh.lock`` (removed by
the last node that leaves). Nothing else in the directory is ever touched: a file is
swept as a dead node's only when its name follows this pattern, it is a socket (its
sidecar: a regular file) and the process named in it is gone (:func:`stale_node`).
"""

from __future__ import annotations

import itertools
import json
import os
import re
import stat
import struct
from pathlib import Path
from typing import Any

import can

HEADER = struct.Struct("<dIBBBB")
KIND_FRAME, KIND_HELLO = 0, 1
EXTENDED, REMOTE, ERROR, FD, BRS, ESI = 1, 2, 4, 8, 16, 32
SOCKET_PATH_MAX = 107  # sun_path is 108 bytes with its NUL
NODE_PREFIX = "emb-mesh-"
LOCK_NAME = ".emb-mesh.lock"
SOCKET_GLOB = NODE_PREFIX + "*.sock"
_NODE_NAME = re.compile(r"emb-mesh-([0-9]+)-([0-9]+)\.sock")
_names = itertools.count()


def node_socket_path(channel_dir: Path) -> Path:
    """A fresh socket path in ``channel_dir`` for a bus of this process."""
    return channel_dir / f"{NODE_PREFIX}{os.getpid()}-{next(_names)}.sock"


def node_pid(path: Path) -> int | None:
    """The pid named in a node socket's file name, None when the name is not a node's."""
    found = _NODE_NAME.fullmatch(path.name)
    return int(found.group(1)) if found else None


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:
        return True  # someone else's process: alive
    return True


def stale_node(path: Path) -> bool:
    """True only when ``path`` is provably a dead node's socket: a node's name, a socket
    (not a regular file or a link) and its process gone."""
    pid = node_pid(path)
    if pid is None or pid == os.getpid():
        return False
    try:
        if not stat.S_ISSOCK(path.lstat().st_mode):
            return False
    except OSError:
        return False
    return not _pid_alive(pid)


def remove_stale_node(path: Path) -> None:
    """Remove a dead node's socket and its sidecar (a regular file), when
    :func:`stale_node` proves them its own; anything else stays."""
    if not stale_node(path):
        return
    side = filters_path(path)
    try:
        if stat.S_ISREG(side.lstat().st_mode):
            side.unlink()
    except OSError:
        pass
    try:
        path.unlink()
    except OSError:
        pass


def filters_path(socket_path: Path) -> Path:
    """The sidecar file where the node of ``socket_path`` publishes its filters."""
    return socket_path.with_suffix(".filters")


def _flags(msg: can.Message) -> int:
    return ((EXTENDED if msg.is_extended_id else 0) | (REMOTE if msg.is_remote_frame else 0)
            | (ERROR if msg.is_error_frame else 0) | (FD if msg.is_fd else 0)
            | (BRS if msg.bitrate_switch else 0) | (ESI if msg.error_state_indicator else 0))


def encode_frame(msg: can.Message, timestamp_s: float) -> bytes:
    """The wire record of ``msg`` (header + data), stamped ``timestamp_s`` (monotonic s)."""
    data = bytes(msg.data)
    return HEADER.pack(timestamp_s, msg.arbitration_id, KIND_FRAME, _flags(msg), msg.dlc,
                       len(data)) + data


def encode_hello(can_filters: Any) -> bytes:
    """The hello record announcing ``can_filters`` (None: every frame)."""
    body = json.dumps({"filters": can_filters}).encode()
    return HEADER.pack(0.0, len(body), KIND_HELLO, 0, 0, 0) + body


def decode_frame(buf: bytes | bytearray, pos: int) -> tuple[float, can.Message]:
    """(send stamp, message) of the frame record at ``pos``; the message's timestamp is
    0.0 (the receiver sets it on delivery)."""
    sent_s, ident, _, flags, dlc, length = HEADER.unpack_from(buf, pos)
    start = pos + HEADER.size
    return sent_s, can.Message(
        timestamp=0.0, arbitration_id=ident, is_extended_id=bool(flags & EXTENDED),
        is_remote_frame=bool(flags & REMOTE), is_error_frame=bool(flags & ERROR),
        is_fd=bool(flags & FD), bitrate_switch=bool(flags & BRS),
        error_state_indicator=bool(flags & ESI), dlc=dlc, data=bytes(buf[start:start + length]),
        channel=None, is_rx=True, check=False)


def take_records(buf: bytearray, frames: list[tuple[float, can.Message]]) -> list[list[dict] | None]:
    """Parse the complete records at the front of ``buf`` and remove them from it: frames
    are appended to ``frames`` as (send stamp, message), in order; returns the filters of
    the hellos among them, in order (an incomplete last record stays in ``buf``)."""
    hellos: list[list[dict] | None] = []
    pos, size = 0, HEADER.size
    while len(buf) - pos >= size:
        _, ident, kind, _, _, length = HEADER.unpack_from(buf, pos)
        body = ident if kind == KIND_HELLO else length
        if len(buf) - pos < size + body:
            break
        if kind == KIND_HELLO:
            hellos.append(json.loads(bytes(buf[pos + size:pos + size + body]))["filters"])
        else:
            frames.append(decode_frame(buf, pos))
        pos += size + body
    del buf[:pos]
    return hellos


def matches(filters: list[dict] | None, msg: can.Message) -> bool:
    """Whether acceptance ``filters`` (python-can ``can_filters``; None/empty: all) take ``msg``."""
    if not filters:
        return True
    for f in filters:
        if "extended" in f and f["extended"] != msg.is_extended_id:
            continue
        if (msg.arbitration_id ^ f["can_id"]) & f["can_mask"] == 0:
            return True
    return False


def publish_filters(socket_path: Path, filters: list[dict] | None) -> None:
    """Write ``filters`` to the sidecar of ``socket_path`` (atomically: a rename)."""
    tmp = socket_path.with_suffix(".filters-new")
    tmp.write_text(json.dumps({"filters": filters}))
    tmp.replace(filters_path(socket_path))


def read_filters(path: Path) -> list[dict] | None:
    """A node's published filters (None: receives everything, or not readable)."""
    try:
        return json.loads(path.read_text())["filters"]
    except (OSError, ValueError, KeyError, TypeError):
        return None
