"""Lifecycle of the default bus: a python-can-remote server on 127.0.0.1.

``python -m can_remote --interface=virtual --channel=CH -H 127.0.0.1 -p PORT`` is
started as a supervised child (same interpreter), on a free loopback port. The
server is ready when its port accepts TCP connections (a client that connects
earlier gets ConnectionRefusedError and does not retry). Clients then use
``can.Bus(interface="remote", channel=server.url)``. Each client gets its own
server-side ``virtual`` bus on the same channel, so all clients share one bus.

Only loopback hosts are accepted (network policy). The server's own log goes to
``log_dir/bus-server.err``.
"""

from __future__ import annotations

import ipaddress
import socket
import time
from pathlib import Path

from firmware_model.errors import InputError
from hil.bus.selection import BusSpec
from hil.process.supervisor import Child, Supervisor

SERVER_MODULE = "can_remote"


def free_loopback_port(host: str = "127.0.0.1") -> int:
    """A TCP port that was free on ``host`` a moment ago (the OS picks it)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind((host, 0))
        return int(sock.getsockname()[1])


def port_accepts(host: str, port: int, timeout_s: float = 0.2) -> bool:
    """True when a TCP connection to ``host:port`` succeeds."""
    try:
        with socket.create_connection((host, port), timeout=timeout_s):
            return True
    except OSError:
        return False


def check_loopback(host: str) -> None:
    try:
        ok = ipaddress.ip_address(host).is_loopback
    except ValueError:
        ok = False
    if not ok or ipaddress.ip_address(host).version != 4:
        raise InputError(f"bus server host {host!r}: must be an IPv4 loopback address")


class RemoteBusServer:
    """A python-can-remote server child; a context manager (stops it on exit)."""

    def __init__(
        self,
        supervisor: Supervisor,
        *,
        host: str = "127.0.0.1",
        port: int | None = None,
        channel: str = "emb_hil",
        start_timeout_s: float = 15.0,
        attempts: int = 3,
    ) -> None:
        check_loopback(host)
        self.supervisor = supervisor
        self.host = host
        self.port = port
        self.channel = channel
        self.start_timeout_s = start_timeout_s
        self.attempts = attempts
        self.child: Child | None = None

    @property
    def url(self) -> str:
        if self.port is None:
            raise RuntimeError("server not started")
        return f"ws://{self.host}:{self.port}/"

    def spec(self) -> BusSpec:
        """The :class:`BusSpec` clients use to join this server."""
        return BusSpec(interface="remote", channel=self.url)

    def __enter__(self) -> RemoteBusServer:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def start(self) -> str:
        """Start the server and wait until its port accepts; return its URL.

        A port taken between choosing and binding is retried on a new free port
        (``attempts`` times); a server that does not come up raises RuntimeError
        with the tail of its log.
        """
        fixed_port = self.port
        last_error = ""
        for _ in range(self.attempts):
            port = fixed_port if fixed_port is not None else free_loopback_port(self.host)
            child = self.supervisor.start(
                "bus-server",
                SERVER_MODULE,
                [
                    "--interface=virtual",
                    f"--channel={self.channel}",
                    "-H",
                    self.host,
                    "-p",
                    str(port),
                ],
            )
            deadline = time.monotonic() + self.start_timeout_s
            while time.monotonic() < deadline and child.poll() is None:
                if port_accepts(self.host, port):
                    self.port, self.child = port, child
                    return self.url
                time.sleep(0.02)
            last_error = child.log_tail() or f"no answer on port {port}"
            self.supervisor.stop(child)
            if fixed_port is not None:
                break
        raise RuntimeError(f"python-can-remote server did not start: {last_error}")

    def stop(self) -> None:
        """Stop the server (by its PID); idempotent."""
        if self.child is not None:
            self.supervisor.stop(self.child)

    def alive(self) -> bool:
        return self.child is not None and self.child.poll() is None


def server_log_path(log_dir: Path) -> Path:
    return Path(log_dir) / "bus-server.err"
