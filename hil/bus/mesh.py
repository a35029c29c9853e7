"""``emb-mesh``: a CAN bus between the processes of one machine, with no server.

A python-can interface (``can.Bus(interface="emb-mesh", channel=DIR)``, registered
through python-can's ``can.interface`` entry point, so ``can.logger``, ``can.player``
and every tool built on python-can use it too). The channel is a directory; every bus
opened on it is one node and binds a unix-domain stream socket there. A node joining
connects to every node already present (under an ``flock`` on ``DIR/.lock``, so each
pair of nodes gets exactly one connection); a send writes the frame to every peer
directly: one kernel hop per frame and no relay process, which is where
python-can-remote spends its time (``emb-hil bench hil`` measures both).

What it models of a CAN bus, and what not:

* every node receives every frame sent by the others (never its own unless
  ``receive_own_messages=True``); frames from one sender arrive in send order, and a
  recorder (a node without filters) sees every answer after the frame that caused it
  (catch-all listeners are written first; each receive batch is sorted by send time),
  as long as its socket keeps up: a frame that has to wait in a sender's queue for a
  full recorder socket (or is dropped there) can reach the recorder after its answer;
* acceptance filters: a node publishes its ``can_filters`` before it joins (a sidecar
  file next to its socket) and every later ``set_filters`` in a hello record, and
  senders skip a peer whose filters reject the frame, as a CAN controller's hardware
  filter never wakes its CPU; python-can's own software filter then runs on receive
  as on every bus. A later ``set_filters`` that *widens* the filters reaches a sender
  at that sender's next receive: until then frames outside the old filters may not
  reach the node (a sender that never receives keeps the old filters);
* the timestamp is the frame's send time, the same at every receiver, as a CAN
  controller's hardware stamp marks the frame on the wire (and as python-can's
  ``virtual`` interface stamps): the record carries the sender's ``time.monotonic()``
  at send (one clock for all processes of a machine), which the receiver puts on the
  wall clock (``+ time.time() - time.monotonic()``, read when its bus opened, to within
  a microsecond or so: :func:`_wall_minus_monotonic_s`; a wall clock set between two
  buses' opening shifts one against the other). So a stamp does not depend on when the
  receiver reads: a recorder that reads in batches logs the same times as one woken by
  every frame. A receiver's stamps never decrease: a frame delivered after one sent
  later is stamped as that one (a write under way while the receiver read its other
  peers: microseconds; a frame that waited in its sender's queue for a receiver that
  fell behind: as long as it waited). The send stamp also orders what a receiver reads
  from several peers (``MeshBus._drain``);
* a receiver that does not keep up: frames wait in the kernel socket buffer, then in a
  per-peer send queue of at most ``max_pending_frames`` frames (default 20 000); past
  that the frame is dropped for that receiver and counted in ``overrun_frames``, as a
  CAN controller's receive FIFO overruns. No queue grows without bound;
* no bandwidth, arbitration or error frames (as python-can-remote and ``virtual``);
* a node that dies (even ``kill -9``) simply leaves: its peers see the connection
  close; its stale socket file is removed by the next node that joins.

Only unix-domain sockets: nothing leaves the machine. The wire record is a 16-byte
header ``<dIBBBB`` (send stamp s, identifier or hello length, kind, flags, DLC, data
length) followed by the data bytes; kind 1 (hello) carries the sender's filters as JSON.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import itertools
import json
import os
import select
import socket
import struct
import threading
import time
from collections import deque
from collections.abc import Callable
from pathlib import Path
from typing import Any

import can

INTERFACE = "emb-mesh"
_HEADER = struct.Struct("<dIBBBB")
_KIND_FRAME, _KIND_HELLO = 0, 1
_EXTENDED, _REMOTE, _ERROR, _FD, _BRS, _ESI = 1, 2, 4, 8, 16, 32
_SOCKET_PATH_MAX = 107  # sun_path is 108 bytes with its NUL
_READ_CHUNK = 1 << 16
_names = itertools.count()


def _flags(msg: can.Message) -> int:
    return ((_EXTENDED if msg.is_extended_id else 0) | (_REMOTE if msg.is_remote_frame else 0)
            | (_ERROR if msg.is_error_frame else 0) | (_FD if msg.is_fd else 0)
            | (_BRS if msg.bitrate_switch else 0) | (_ESI if msg.error_state_indicator else 0))


def encode_frame(msg: can.Message, timestamp_s: float) -> bytes:
    """The wire record of ``msg`` (header + data)."""
    data = bytes(msg.data)
    return _HEADER.pack(timestamp_s, msg.arbitration_id, _KIND_FRAME, _flags(msg), msg.dlc,
                        len(data)) + data


def encode_hello(can_filters: Any) -> bytes:
    body = json.dumps({"filters": can_filters}).encode()
    return _HEADER.pack(0.0, len(body), _KIND_HELLO, 0, 0, 0) + body


def _matches(filters: list[dict] | None, msg: can.Message) -> bool:
    if not filters:
        return True
    for f in filters:
        if "extended" in f and f["extended"] != msg.is_extended_id:
            continue
        if (msg.arbitration_id ^ f["can_id"]) & f["can_mask"] == 0:
            return True
    return False


class _Peer:
    """One connection to another node: its receive buffer, send queue and filters."""

    __slots__ = ("sock", "rx", "tx", "tx_frames", "filters")

    def __init__(self, sock: socket.socket) -> None:
        sock.setblocking(False)
        self.sock = sock
        self.rx = bytearray()
        self.tx = bytearray()  # bytes the kernel did not take yet
        self.tx_frames = 0  # frames (approximately) in ``tx``
        self.filters: list[dict] | None = None  # None: not told yet, send everything

    def write(self, record: bytes, max_pending_frames: int, *, always: bool = False) -> bool:
        """Queue ``record`` and push what the kernel takes; False = dropped (overrun).
        ``always``: never dropped (hellos: a peer must learn our filters)."""
        if self.tx:
            if self.tx_frames >= max_pending_frames and not always:
                return False
            self.tx += record
            self.tx_frames += 1
            self.flush()
            return True
        try:
            sent = self.sock.send(record)
        except BlockingIOError:
            sent = 0
        if sent < len(record):
            self.tx += record[sent:]
            self.tx_frames = 1
        return True

    def flush(self) -> None:
        """Push queued bytes; raises OSError when the peer is gone."""
        if not self.tx:
            return
        try:
            sent = self.sock.send(self.tx)
        except BlockingIOError:
            return
        del self.tx[:sent]
        # frames still (partly) queued: at most one per header's worth of bytes
        self.tx_frames = min(self.tx_frames, -(-len(self.tx) // _HEADER.size))


class MeshBus(can.BusABC):
    """See the module docstring. ``channel``: the directory shared by the nodes."""

    def __init__(self, channel: Any, can_filters: Any = None, receive_own_messages: bool = False,
                 max_pending_frames: int = 20_000, **kwargs: Any) -> None:
        if not channel:
            raise ValueError("emb-mesh needs a channel: a directory shared by the nodes")
        self._dir = Path(str(channel))
        self._peers: dict[int, _Peer] = {}
        # send (any thread: a Notifier's, send_periodic's) against recv: the peer table
        # and each peer's send queue change only under this lock; select waits outside it
        self._lock = threading.RLock()
        self._send_order: list[tuple[int, _Peer]] = []
        self._rx: deque[can.Message] = deque()
        self._held: list[tuple[float, can.Message]] = []  # read, sent after the last cut
        # the wall clock at open, advanced by the monotonic clock: the frames' stamps
        self._wall_minus_monotonic_s = _wall_minus_monotonic_s()
        self._last_stamp_s = 0.0  # the last delivered frame's stamp (they never decrease)
        self._own = bool(receive_own_messages)
        self._max_pending = int(max_pending_frames)
        self._hello = encode_hello(None)
        self.overrun_frames = 0  # frames dropped because a receiver fell behind
        self.rx_frames = 0  # frames read off the sockets (before python-can's filter)
        self.channel_info = f"emb-mesh {self._dir}"
        self._path = self._dir / f"{os.getpid()}-{next(_names)}.sock"
        if len(os.fsencode(self._path)) > _SOCKET_PATH_MAX:
            raise ValueError(f"emb-mesh channel {self._dir}: path too long for a unix socket")
        self._dir.mkdir(mode=0o700, parents=True, exist_ok=True)
        self._listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        self._joins = select.poll()
        self._readers: list[socket.socket] = [self._listener]
        self._catch_all = not can_filters  # a recorder: reads every peer on each pass
        self._joined = False
        # sets the hello and publishes the filters (before the socket exists)
        super().__init__(channel, can_filters=can_filters, **kwargs)
        try:
            self._join()
        except OSError:
            self._listener.close()
            raise

    # --- membership -------------------------------------------------------------
    def _join(self) -> None:
        with open(self._dir / ".lock", "a") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            with contextlib.suppress(FileNotFoundError):
                self._path.unlink()  # left by a killed process whose pid we now have
            self._listener.bind(str(self._path))
            self._listener.listen(64)
            self._listener.setblocking(False)
            # send() looks here for nodes that connected (0.5 us) instead of trying an
            # accept each time (5 us: a failing syscall and an exception)
            self._joins.register(self._listener, select.POLLIN)
            for other in sorted(self._dir.glob("*.sock")):
                if other != self._path:
                    self._connect(other)
        self._joined = True

    def _connect(self, path: Path) -> None:
        sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        try:
            sock.connect(str(path))
        except OSError as err:
            sock.close()
            if err.errno in (errno.ECONNREFUSED, errno.ENOENT):
                for stale in (path, path.with_suffix(".filters")):
                    with contextlib.suppress(OSError):
                        stale.unlink()  # left by a node that died; nobody listens
                return
            raise
        self._add(sock, _read_filters(path.with_suffix(".filters")))

    def _add(self, sock: socket.socket, filters: list[dict] | None = None) -> None:
        with self._lock:
            peer = _Peer(sock)
            peer.filters = filters
            self._peers[sock.fileno()] = peer
            self._reorder()
            try:
                peer.write(self._hello, self._max_pending, always=True)
            except OSError:  # it left (or died) before we took its connection
                self._drop(sock.fileno())

    def _accept(self) -> None:
        """Take every node that connected since the last look (never blocks)."""
        with self._lock:
            while True:
                try:
                    sock, _ = self._listener.accept()
                except (BlockingIOError, InterruptedError):
                    return
                self._add(sock)

    def _drop(self, fd: int) -> None:
        with self._lock:
            peer = self._peers.pop(fd, None)
            if peer is not None:
                peer.sock.close()
                self._reorder()

    def _reorder(self) -> None:
        """Catch-all listeners (loggers, analysers) first, peers with acceptance
        filters (the nodes that answer) after: a frame is in every recorder's socket
        before any node can react to it, so a recorder never holds an answer without
        the frame that caused it (see ``_drain``)."""
        self._send_order = sorted(self._peers.items(), key=lambda item: item[1].filters is not None)
        self._readers = [self._listener, *(p.sock for p in self._peers.values())]

    @property
    def peer_count(self) -> int:
        return len(self._peers)

    # --- python-can hooks -----------------------------------------------------------
    def _apply_filters(self, filters: Any) -> None:
        with self._lock:
            listed = [dict(f) for f in filters] if filters else None
            self._catch_all = listed is None
            self._hello = encode_hello(listed)
            # for nodes that join later: they read it before their first frame to us
            tmp = self._path.with_suffix(".filters-new")
            tmp.write_text(json.dumps({"filters": listed}))
            tmp.replace(self._path.with_suffix(".filters"))
            told = list(self._peers.items())
            if self._joined:
                self._accept()  # nodes not taken yet get this hello as they are added
            for fd, peer in told:
                try:
                    peer.write(self._hello, self._max_pending, always=True)
                except OSError:
                    self._drop(fd)

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        """Write ``msg`` to every peer whose filters accept it; never blocks."""
        with self._lock:
            if self._joins.poll(0):
                self._accept()
            sent_s = time.monotonic()
            record = encode_frame(msg, sent_s)
            for fd, peer in self._send_order:
                if not _matches(peer.filters, msg):
                    continue
                try:
                    if not peer.write(record, self._max_pending):
                        self.overrun_frames += 1
                except OSError:
                    self._drop(fd)
            if self._own:
                _, own = _message(record, 0)
                own.timestamp, own.is_rx = self._stamp(sent_s), False
                self._rx.append(own)

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        if self._rx:
            return self._rx.popleft(), False
        deadline = None if timeout is None else time.perf_counter() + timeout
        while True:
            readable: list[socket.socket] = []
            if not self._held:  # else: re-read at once, the held frames are due
                wait = None if deadline is None else max(0.0, deadline - time.perf_counter())
                with self._lock:
                    readers = self._readers
                    writers = [p.sock for p in self._peers.values() if p.tx]
                readable, writable = _wait(readers, writers, wait)
                for sock in writable:
                    self._flush(sock.fileno())
                if self._listener in readable:
                    self._accept()
            if self._held or (self._catch_all and readable):
                self._drain(None)
            elif readable:
                self._drain([s.fileno() for s in readable if s is not self._listener])
            if self._rx:
                return self._rx.popleft(), False
            if deadline is not None and time.perf_counter() >= deadline:
                return None, False

    def _flush(self, fd: int) -> None:
        with self._lock:
            peer = self._peers.get(fd)
            if peer is None:
                return
            try:
                peer.flush()
            except OSError:
                self._drop(fd)

    def _drain(self, fds: list[int] | None) -> None:
        """Read every peer (``fds``: only these) and deliver, in send-stamp order, the
        frames sent before now. A node with acceptance filters reads only the peers its
        wait found readable (the order across peers is promised to recorders only).

        Why this gives a recorder the bus's causal order: catch-all listeners are
        written first (``_reorder``), so the cause of any answer is in our socket
        before the answer is even stamped. Every frame stamped before ``cut_s`` (taken
        before reading) therefore has its cause read by the end of this pass, and is
        delivered with it, sorted; a frame stamped after ``cut_s`` waits for the next
        pass (at once). Each socket alone keeps its sender's order.
        """
        with self._lock:
            cut_s = time.monotonic()
            batch, self._held = self._held, []
            for fd in list(self._peers) if fds is None else fds:
                self._read(fd, batch)
            if not batch:
                return
            batch.sort(key=_send_stamp)
            for sent_s, msg in batch:
                if sent_s > cut_s:
                    self._held.append((sent_s, msg))
                else:
                    msg.timestamp = self._stamp(sent_s)
                    self._rx.append(msg)
                    self.rx_frames += 1

    def _stamp(self, sent_s: float) -> float:
        """The timestamp of a frame sent at ``sent_s`` (monotonic s): wall-clock s, never
        below the previous frame's."""
        self._last_stamp_s = max(sent_s + self._wall_minus_monotonic_s, self._last_stamp_s)
        return self._last_stamp_s

    def _read(self, fd: int, batch: list[tuple[float, can.Message]]) -> None:
        peer = self._peers.get(fd)
        if peer is None:
            return
        buf = peer.rx
        while True:
            try:
                part = peer.sock.recv(_READ_CHUNK)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:
                part = b""
            if not part:
                self._drop(fd)  # the other node left (or died); parse what it sent
                break
            buf += part
            if len(part) < _READ_CHUNK:
                break
        pos, size = 0, _HEADER.size
        while len(buf) - pos >= size:
            _, ident, kind, _, _, length = _HEADER.unpack_from(buf, pos)
            body = ident if kind == _KIND_HELLO else length
            if len(buf) - pos < size + body:
                break
            if kind == _KIND_HELLO:
                peer.filters = json.loads(bytes(buf[pos + size:pos + size + body]))["filters"]
                self._reorder()
            else:
                batch.append(_message(buf, pos))
            pos += size + body
        del buf[:pos]

    def shutdown(self, flush_timeout_s: float = 0.5) -> None:
        """Leave the bus: queued frames get up to ``flush_timeout_s`` to reach their
        peers; what is still queued then is counted in ``overrun_frames``."""
        if self._is_shutdown:
            return
        deadline = time.perf_counter() + flush_timeout_s
        while True:
            with self._lock:
                pending = [p.sock for p in self._peers.values() if p.tx]
            if not pending or time.perf_counter() >= deadline:
                break
            _, writable = _wait([], pending, max(0.0, deadline - time.perf_counter()))
            for sock in writable:
                self._flush(sock.fileno())
        with self._lock:
            self.overrun_frames += sum(p.tx_frames for p in self._peers.values())
            for fd in list(self._peers):
                self._drop(fd)
        with contextlib.suppress(KeyError, ValueError):
            self._joins.unregister(self._listener)
        self._listener.close()
        for own in (self._path, self._path.with_suffix(".filters")):
            with contextlib.suppress(OSError):
                own.unlink()
        super().shutdown()


def _wait(readers: list[socket.socket], writers: list[socket.socket],
          timeout_s: float | None) -> tuple[list[socket.socket], list[socket.socket]]:
    """Ready sockets within ``timeout_s``: ``select`` (microsecond timeout) and, for a
    process with descriptors past FD_SETSIZE, ``poll`` (millisecond timeout). A socket
    closed meanwhile by another thread gives nothing ready (the caller loops on)."""
    try:
        readable, writable, _ = select.select(readers, writers, [], timeout_s)
        return readable, writable
    except InterruptedError:
        return [], []
    except ValueError:  # a descriptor >= FD_SETSIZE (or -1: closed meanwhile)
        pass
    except OSError:
        return [], []
    poller = select.poll()
    by_fd: dict[int, socket.socket] = {}
    for sock in {*readers, *writers}:
        fd = sock.fileno()
        if fd < 0:
            continue
        by_fd[fd] = sock
        poller.register(fd, (select.POLLIN if sock in readers else 0)
                        | (select.POLLOUT if sock in writers else 0))
    try:
        events = poller.poll(None if timeout_s is None else timeout_s * 1e3)
    except InterruptedError:
        return [], []
    ready_in = [by_fd[fd] for fd, ev in events if ev & (select.POLLIN | select.POLLHUP | select.POLLERR)]
    ready_out = [by_fd[fd] for fd, ev in events if ev & select.POLLOUT]
    return ready_in, ready_out


def _wall_minus_monotonic_s(samples: int = 5, monotonic: Callable[[], float] = time.monotonic,
                            wall_clock: Callable[[], float] = time.time) -> float:
    """``time.time() - time.monotonic()`` (s), from the reading whose two monotonic
    readings around the wall clock's were closest (a process preempted in between
    would otherwise shift every stamp of its bus)."""
    best_gap, offset = float("inf"), 0.0
    for _ in range(samples):
        before = monotonic()
        wall = wall_clock()
        after = monotonic()
        if after - before < best_gap:
            best_gap, offset = after - before, wall - (before + after) / 2
    return offset


def _read_filters(path: Path) -> list[dict] | None:
    """A node's published filters (None: receives everything, or not readable)."""
    try:
        return json.loads(path.read_text())["filters"]
    except (OSError, ValueError, KeyError, TypeError):
        return None


def _send_stamp(item: tuple[float, can.Message]) -> float:
    return item[0]


def _message(buf: bytes | bytearray, pos: int) -> tuple[float, can.Message]:
    """(send stamp, message) of the record at ``pos`` (timestamp set on delivery: _stamp)."""
    sent_s, ident, _, flags, dlc, length = _HEADER.unpack_from(buf, pos)
    start = pos + _HEADER.size
    return sent_s, can.Message(
        timestamp=0.0, arbitration_id=ident, is_extended_id=bool(flags & _EXTENDED),
        is_remote_frame=bool(flags & _REMOTE), is_error_frame=bool(flags & _ERROR),
        is_fd=bool(flags & _FD), bitrate_switch=bool(flags & _BRS),
        error_state_indicator=bool(flags & _ESI), dlc=dlc, data=bytes(buf[start:start + length]),
        channel=None, is_rx=True, check=False)
