"""The connections of an ``emb-mesh`` node (:mod:`hil.bus.mesh`) to the other nodes.

:class:`Peer` is one non-blocking unix-domain stream connection with its receive
buffer, its bounded send queue (a frame past ``max_pending_frames`` queued frames is
dropped: the caller counts it as an overrun) and the acceptance filters the other node
announced, and who is on the other end: the other process's pid (``SO_PEERCRED``, the
kernel's word) and the identifiers of the frames it sent (:meth:`MeshBus.id_senders`).
:func:`wait` is the readiness wait over many connections.
"""

from __future__ import annotations

import itertools
import select
import socket
import struct

from hil.bus.mesh_wire import HEADER


class Peer:
    """One connection to another node: its receive buffer, send queue and filters."""

    __slots__ = ("filters", "pid", "rx", "sent_ids", "serial", "sock", "tx", "tx_frames")

    def __init__(self, sock: socket.socket) -> None:
        sock.setblocking(False)
        self.sock = sock
        self.pid = peer_pid(sock)  # the other node's process (0: not known)
        self.serial = next(_serials)  # one connection per pair of nodes: one node
        self.sent_ids: set[int] = set()  # arbitration ids of the frames it sent us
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
        self.tx_frames = min(self.tx_frames, -(-len(self.tx) // HEADER.size))


_serials = itertools.count(1)
_UCRED = struct.Struct("3i")  # pid, uid, gid


def peer_pid(sock: socket.socket) -> int:
    """The pid of the process on the other end of a unix socket (0 when not known)."""
    try:
        return _UCRED.unpack(sock.getsockopt(socket.SOL_SOCKET, socket.SO_PEERCRED,
                                             _UCRED.size))[0]
    except (OSError, AttributeError):
        return 0


def wait(readers: list[socket.socket], writers: list[socket.socket],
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
