"""``emb-mesh``: a CAN bus between the processes of one machine, with no server.

A python-can interface (``can.Bus(interface="emb-mesh", channel=DIR)``, registered
through python-can's ``can.interface`` entry point, so ``can.logger``, ``can.player``
and every tool built on python-can use it too). The channel is a directory; every bus
opened on it is one node and binds a unix-domain stream socket there. A node joining
connects to every node already present (under an ``flock`` on ``DIR/.emb-mesh.lock``, so each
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
* the timestamp is the frame's send time, the same at every receiver, on the wall
  clock, never decreasing at one receiver (:mod:`hil.bus.mesh_clock`); the send stamp
  also orders what a receiver reads from several peers (``MeshBus._drain``);
* a receiver that does not keep up: frames wait in the kernel socket buffer, then in a
  per-peer send queue of at most ``max_pending_frames`` frames (default 20 000); past
  that the frame is dropped for that receiver and counted in ``overrun_frames``, as a
  CAN controller's receive FIFO overruns. No queue grows without bound;
* no bandwidth, arbitration or error frames (as python-can-remote and ``virtual``);
* a node that dies (even ``kill -9``) simply leaves: its peers see the connection
  close; its stale socket file is removed by the next node that joins (only files
  provably a dead node's: :func:`hil.bus.mesh_wire.stale_node`; nothing else in the
  channel directory is ever touched, and the last node to leave removes the lock);
* who sent what: each connection is one other node, so a receiver knows exactly which
  node sent each frame (:meth:`MeshBus.id_senders`: two nodes sending one identifier
  is a bus conflict, :mod:`hil.run.loop`).

The channel must be a directory this user owns and can write (:func:`check_channel`:
a ValueError in one line otherwise, before anything is created); the filesystem root
is refused.

Only unix-domain sockets: nothing leaves the machine. The records on the sockets and
the files in the channel directory are :mod:`hil.bus.mesh_wire`; the connections,
their send queues and the readiness wait are :mod:`hil.bus.mesh_peer`; the stamps'
clocks are :mod:`hil.bus.mesh_clock`.
"""

from __future__ import annotations

import contextlib
import errno
import os
import select
import socket
import stat
import threading
import time
from collections import deque
from pathlib import Path
from typing import Any

import can
from hil.bus.mesh_channel import channel_lock, check_channel, own_lock_file
from hil.bus.mesh_clock import wall_minus_monotonic_s as _wall_minus_monotonic_s
from hil.bus.mesh_peer import Peer, wait
from hil.bus.mesh_wire import (
    SOCKET_GLOB,
    SOCKET_PATH_MAX,
    decode_frame,
    encode_frame,
    encode_hello,
    filters_path,
    matches,
    node_pid,
    node_socket_path,
    publish_filters,
    read_filters,
    remove_stale_node,
    take_records,
)

__all__ = ["INTERFACE", "MeshBus", "check_channel"]

INTERFACE = "emb-mesh"
_READ_CHUNK = 1 << 16  # bytes per recv from one peer


class MeshBus(can.BusABC):
    """See the module docstring. ``channel``: the directory shared by the nodes."""

    def __init__(self, channel: Any, can_filters: Any = None, receive_own_messages: bool = False,
                 max_pending_frames: int = 20_000, **kwargs: Any) -> None:
        self._dir = check_channel(channel)
        self._peers: dict[int, Peer] = {}
        # send (any thread: a Notifier's, send_periodic's) against recv: the peer table
        # and each peer's send queue change only under this lock; select waits outside it
        self._lock = threading.RLock()
        self._send_order: list[tuple[int, Peer]] = []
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
        self._path = node_socket_path(self._dir)
        if len(os.fsencode(self._path)) > SOCKET_PATH_MAX:
            raise ValueError(f"emb-mesh channel {self._dir}: path too long for a unix socket")
        self._dir.mkdir(mode=0o700, parents=True, exist_ok=True)
        self._left_senders: list[tuple[int, int, set[int]]] = []  # peers gone: (serial, pid, ids)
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
        with channel_lock(self._dir):
            with contextlib.suppress(OSError):  # left by a killed process whose pid we have
                if stat.S_ISSOCK(self._path.lstat().st_mode):
                    self._path.unlink()
            self._listener.bind(str(self._path))
            self._listener.listen(64)
            self._listener.setblocking(False)
            # send() polls the listener for nodes that connected instead of trying an
            # accept each time (a failing syscall and an exception on every send)
            self._joins.register(self._listener, select.POLLIN)
            for other in sorted(self._dir.glob(SOCKET_GLOB)):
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
                remove_stale_node(path)  # left by a node that died (only when provably)
                return
            raise
        self._add(sock, read_filters(filters_path(path)))

    def _add(self, sock: socket.socket, filters: list[dict] | None = None) -> None:
        with self._lock:
            peer = Peer(sock)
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
                if peer.sent_ids:
                    self._left_senders.append((peer.serial, peer.pid, peer.sent_ids))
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

    def id_senders(self) -> dict[int, list[int]]:
        """Arbitration id -> the pids of the nodes (one per connection, so two nodes of
        one process count twice) that sent this bus frames with it, peers that left
        included; exact, from the connections the frames came on."""
        with self._lock:
            senders = [(p.serial, p.pid, p.sent_ids) for p in self._peers.values()]
            senders += self._left_senders
        out: dict[int, list[tuple[int, int]]] = {}
        for serial, pid, ids in senders:
            for ident in ids:
                out.setdefault(ident, []).append((serial, pid))
        return {ident: [pid for _, pid in sorted(nodes)] for ident, nodes in sorted(out.items())}

    # --- python-can hooks -----------------------------------------------------------
    def _apply_filters(self, filters: Any) -> None:
        with self._lock:
            listed = [dict(f) for f in filters] if filters else None
            self._catch_all = listed is None
            self._hello = encode_hello(listed)
            # for nodes that join later: they read it before their first frame to us
            publish_filters(self._path, listed)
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
                if not matches(peer.filters, msg):
                    continue
                try:
                    if not peer.write(record, self._max_pending):
                        self.overrun_frames += 1
                except OSError:
                    self._drop(fd)
            if self._own:
                _, own = decode_frame(record, 0)
                own.timestamp, own.is_rx = self._stamp(sent_s), False
                self._rx.append(own)

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        if self._rx:
            return self._rx.popleft(), False
        deadline = None if timeout is None else time.perf_counter() + timeout
        while True:
            readable: list[socket.socket] = []
            if not self._held:  # else: re-read at once, the held frames are due
                timeout_s = None if deadline is None else max(0.0, deadline - time.perf_counter())
                with self._lock:
                    readers = self._readers
                    writers = [p.sock for p in self._peers.values() if p.tx]
                readable, writable = wait(readers, writers, timeout_s)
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
        first = len(batch)
        hellos = take_records(buf, batch)
        if len(batch) > first:
            peer.sent_ids.update(msg.arbitration_id for _, msg in batch[first:])
        if hellos:
            peer.filters = hellos[-1]
            self._reorder()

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
            _, writable = wait([], pending, max(0.0, deadline - time.perf_counter()))
            for sock in writable:
                self._flush(sock.fileno())
        with self._lock:
            self.overrun_frames += sum(p.tx_frames for p in self._peers.values())
            for fd in list(self._peers):
                self._drop(fd)
        with contextlib.suppress(KeyError, ValueError):
            self._joins.unregister(self._listener)
        self._listener.close()
        try:
            with channel_lock(self._dir, create=False) as lock_path:
                for own in (self._path, filters_path(self._path)):
                    with contextlib.suppress(OSError):
                        own.unlink()
                if (lock_path is not None and own_lock_file(lock_path) and not any(
                        node_pid(p) is not None and p.is_socket()
                        for p in self._dir.glob(SOCKET_GLOB))):
                    lock_path.unlink()  # the last node: leave the directory as found
        except OSError:  # the directory is gone (a managed channel removed): nothing left
            pass
        super().shutdown()


def _send_stamp(item: tuple[float, can.Message]) -> float:
    return item[0]
