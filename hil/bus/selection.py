"""Bus selection: which python-can bus the HIL nodes talk over.

A :class:`BusSpec` names a python-can interface and channel (plus optional
python-can config file / context and extra keyword options). It is passed to child
processes as command-line flags (:meth:`BusSpec.to_argv`), so every node of a run
opens the same bus. :func:`open_bus` owns the invariants of every bus we open:

* ``receive_own_messages=False`` is always passed explicitly (interfaces differ in
  their default; python-can-remote forwards it to its server-side bus);
* receive filters are given to the constructor (python-can-remote ignores a later
  ``set_filters``);
* a bus that cannot be opened raises :class:`InputError` naming the bus.

Interface names (``--bus``):

``emb-mesh`` (default) :mod:`hil.bus.mesh`, unix-domain sockets between the processes,
            no server. Without ``--channel`` the command makes a private directory
            and removes it at the end; with ``--channel DIR`` it joins the nodes on DIR
            (one ``emb-hil run`` per DIR: :func:`hil.bus.managed.claim_run_channel`;
            loggers and single nodes may join it too).
``remote``  python-can-remote. Without ``--channel`` the command starts and stops its
            own server on python-can's ``virtual`` interface bound to 127.0.0.1 on a
            free port; with ``--channel ws://127.0.0.1:PORT/`` it joins that server.
``virtual`` python-can's in-process virtual bus: ``emb-hil run`` then runs all nodes
            as threads of one process (debugging).
``config``  resolved entirely by python-can's own configuration: ``CAN_INTERFACE``,
            ``CAN_CHANNEL``, ``CAN_BITRATE``, ``CAN_CONFIG`` (JSON), config files
            (``~/can.conf``, ``/etc/can.conf``, ``~/.can``, ``~/.canrc``) or the file
            given with ``--can-config``; ``--can-context`` selects a section.
any other   a python-can interface name (``socketcan``, ``pcan``, ``kvaser``, ...),
            e.g. ``--bus socketcan --channel vcan0``.

Without ``--bus``: if ``CAN_INTERFACE`` or ``CAN_CONFIG`` is set in the environment the
``config`` resolution is used (a real adapter needs no flag); a ``--channel`` that is a
``ws://`` URL means ``remote``; otherwise ``emb-mesh``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import can

from firmware_model.errors import InputError

#: what any bus raises when its transport is gone (server died, adapter unplugged);
#: :func:`bus_gone_errors` adds python-can-remote's own exception where that is loaded
BUS_GONE_ERRORS: tuple[type[BaseException], ...] = (OSError, can.CanError)


def bus_gone_errors() -> tuple[type[BaseException], ...]:
    """:data:`BUS_GONE_ERRORS`, plus python-can-remote's ``WebsocketClosed`` (raised when
    the server closes the socket) once a remote bus has loaded that package. Only a
    ``remote`` bus imports it (about 65 ms of start-up), so write ``except
    bus_gone_errors():`` (evaluated when an exception arrives, not at import)."""
    websocket = sys.modules.get("can_remote.websocket")
    return BUS_GONE_ERRORS if websocket is None else (*BUS_GONE_ERRORS, websocket.WebsocketClosed)

DEFAULT_INTERFACE = "emb-mesh"
#: names handled by the harness itself besides python-can's interface names
SPECIAL_INTERFACES = ("config",)
#: interfaces a command starts itself when no channel is given (hil.bus.managed)
MANAGED_INTERFACES = ("remote", "emb-mesh")
#: interfaces whose frames all pass through a relay process (python-can-remote's server)
RELAYED_INTERFACES = ("remote",)


@dataclass(frozen=True)
class BusSpec:
    """Which bus to open.

    ``interface`` is a python-can interface name or ``"config"``; ``channel`` is
    None when the interface/config decides. ``options`` are extra keyword arguments
    for ``can.Bus`` (values already typed), sorted by key so specs compare equal.
    """

    interface: str = DEFAULT_INTERFACE
    channel: str | None = None
    config_file: str | None = None
    context: str | None = None
    options: tuple[tuple[str, Any], ...] = field(default_factory=tuple)

    @property
    def needs_managed_bus(self) -> bool:
        """True when the command owns the bus: ``remote`` or ``emb-mesh`` without a
        channel (:mod:`hil.bus.managed` starts a server or makes a directory)."""
        return self.interface in MANAGED_INTERFACES and not self.channel

    @property
    def in_process_only(self) -> bool:
        """True when the bus connects only buses of one process (python-can virtual),
        also when python-can's configuration resolves to it."""
        return self.effective_interface() == "virtual"

    @property
    def relayed(self) -> bool:
        """True when every frame goes through a relay process, so no node ever wakes
        another directly (hil.timing.placement does not pair such nodes)."""
        return self.effective_interface() in RELAYED_INTERFACES

    def effective_interface(self) -> str:
        """The python-can interface this spec opens (``config`` resolved)."""
        if self.interface != "config":
            return self.interface
        return str(bus_kwargs(self, None).get("interface"))

    def with_channel(self, channel: str) -> BusSpec:
        return replace(self, channel=channel)

    def describe(self) -> str:
        chan = self.channel if self.channel else "(config)"
        return f"{self.interface} {chan}"

    def to_argv(self) -> list[str]:
        """Command-line flags that rebuild this spec in a child (see add_bus_arguments)."""
        argv = ["--bus", self.interface]
        if self.channel:
            argv += ["--channel", self.channel]
        if self.config_file:
            argv += ["--can-config", self.config_file]
        if self.context:
            argv += ["--can-context", self.context]
        for key, value in self.options:
            argv += ["--bus-option", f"{key}={json.dumps(value)}"]
        return argv


def add_bus_arguments(parser: argparse.ArgumentParser) -> None:
    """Add --bus/--channel/--can-config/--can-context/--bus-option to ``parser``."""
    group = parser.add_argument_group("bus")
    group.add_argument(
        "--bus",
        default=None,
        metavar="INTERFACE",
        help="python-can interface: emb-mesh (default: unix sockets, no server), remote "
        "(a python-can-remote server on 127.0.0.1 started by the command), virtual (one "
        "process), socketcan, config (python-can's env vars / config files), or any "
        "python-can interface name",
    )
    group.add_argument(
        "--channel", default=None,
        help="bus channel (e.g. a mesh directory, vcan0, ws://127.0.0.1:PORT/)"
    )
    group.add_argument(
        "--can-config", default=None, metavar="PATH", help="python-can config file"
    )
    group.add_argument(
        "--can-context", default=None, metavar="SECTION", help="section of the config file"
    )
    group.add_argument(
        "--bus-option",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="extra can.Bus keyword argument (VALUE as JSON, else a string), repeatable",
    )


def parse_options(items: Sequence[str]) -> tuple[tuple[str, Any], ...]:
    """``["bitrate=500000", "fd=true"]`` -> ``(("bitrate", 500000), ("fd", True))``."""
    options: dict[str, Any] = {}
    for item in items:
        key, sep, raw = item.partition("=")
        if not sep or not key.strip():
            raise InputError(f"--bus-option {item!r}: expected KEY=VALUE")
        try:
            value = json.loads(raw)
        except json.JSONDecodeError:
            value = raw
        options[key.strip()] = value
    return tuple(sorted(options.items()))


def spec_from_args(
    args: argparse.Namespace, environ: Mapping[str, str] | None = None
) -> BusSpec:
    """Build the :class:`BusSpec` selected by parsed flags (and the environment)."""
    env = os.environ if environ is None else environ
    interface = args.bus
    if interface is None:
        has_env = bool(env.get("CAN_INTERFACE") or env.get("CAN_CONFIG"))
        if has_env or args.can_config:
            interface = "config"
        elif args.channel and args.channel.startswith(("ws://", "wss://")):
            interface = "remote"  # the channel names a python-can-remote server
        else:
            interface = DEFAULT_INTERFACE
    if interface not in SPECIAL_INTERFACES and interface not in can.VALID_INTERFACES:
        known = ", ".join(sorted((*SPECIAL_INTERFACES, *can.VALID_INTERFACES)))
        raise InputError(f"--bus {interface!r}: unknown interface (known: {known})")
    if args.can_config and not os.path.isfile(args.can_config):
        raise InputError(f"--can-config {args.can_config}: no such file")
    return BusSpec(
        interface=interface,
        channel=args.channel,
        config_file=args.can_config,
        context=args.can_context,
        options=parse_options(args.bus_option),
    )


def bus_kwargs(spec: BusSpec, can_filters: Sequence[Mapping[str, Any]] | None) -> dict:
    """The keyword arguments handed to ``can.Bus`` for ``spec`` (resolved config)."""
    if spec.needs_managed_bus:
        raise InputError(f"bus {spec.interface}: no channel (a server URL or a mesh directory)")
    given: dict[str, Any] = dict(spec.options)
    if spec.interface != "config":
        given["interface"] = spec.interface
    if spec.channel:
        given["channel"] = spec.channel
    if spec.interface == "config":
        if spec.config_file:
            # an explicit --can-config wins over CAN_* environment variables
            file_cfg = can.util.load_file_config(spec.config_file, spec.context or "default")
            given = {**file_cfg, **given}
        try:
            resolved = dict(
                can.util.load_config(
                    path=spec.config_file, config=given, context=spec.context
                )
            )
        except (can.CanError, ValueError) as err:
            raise InputError(f"bus config: {err}") from err
        if not resolved.get("interface"):
            raise InputError(
                "bus config: python-can found no interface (set CAN_INTERFACE, "
                "CAN_CONFIG or a config file)"
            )
        given = resolved
    given["receive_own_messages"] = False
    if can_filters:
        given["can_filters"] = [dict(f) for f in can_filters]
    return given


def open_bus(
    spec: BusSpec, *, can_filters: Sequence[Mapping[str, Any]] | None = None
) -> can.BusABC:
    """Open the bus ``spec`` with explicit own-message and filter settings.

    ``can_filters`` is a python-can filter list (``{"can_id", "can_mask",
    "extended"}``); None receives everything.
    """
    kwargs = bus_kwargs(spec, can_filters)
    try:
        bus = can.Bus(**kwargs)
    except (can.CanError, OSError, ValueError, ImportError) as err:
        raise InputError(f"bus {spec.describe()}: cannot open: {err}") from err
    _no_delay(bus)
    return bus


def _no_delay(bus: can.BusABC) -> None:
    """Disable Nagle on a TCP-based bus (python-can-remote's client does not; its
    server does). Without it a second small frame right after another waits for the
    first one's ACK: sporadic millisecond stalls in a 1 ms loop."""
    import socket

    sock = getattr(bus, "socket", None)
    if isinstance(sock, socket.socket) and sock.family in (socket.AF_INET, socket.AF_INET6):
        try:
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        except OSError:
            pass


def id_filters(ids: Sequence[int]) -> list[dict[str, Any]]:
    """Exact-match filters for 11-bit identifiers ``ids``."""
    return [{"can_id": i, "can_mask": 0x7FF, "extended": False} for i in sorted(set(ids))]


def close_bus(bus: can.BusABC | None, timeout_s: float = 0.3) -> None:
    """Shut ``bus`` down without raising and within ``timeout_s``.

    python-can-remote's shutdown waits for the server's close handshake (the server
    answers only after its per-client thread's 0.5 s receive timeout) and raises
    ConnectionResetError/BrokenPipeError when the server is gone; neither may keep
    a node from exiting. After ``timeout_s`` the handshake is left to a daemon thread
    (the process is about to exit, or the server to be stopped).
    """
    if bus is None:
        return
    import threading

    def _shutdown() -> None:
        try:
            bus.shutdown()
        except (*bus_gone_errors(), ValueError):
            bus._is_shutdown = True  # the connection is gone; no retry from __del__

    worker = threading.Thread(target=_shutdown, name="bus-shutdown", daemon=True)
    worker.start()
    worker.join(timeout_s)
