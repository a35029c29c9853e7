"""The bus a command owns when no ``--channel`` is given, keyed by interface name.

``remote``    a python-can-remote server child on 127.0.0.1 (:mod:`hil.bus_server`);
``emb-mesh``  a fresh private directory for :mod:`hil.meshbus` (no process at all),
              removed again at the end.

Each manager has ``start()``, ``spec()`` (the :class:`~hil.bus.BusSpec` the nodes
open), ``stop()`` (idempotent), ``alive()`` and ``child`` (its process, or None), and is
a context manager.
"""

from __future__ import annotations

import shutil
import tempfile
from typing import Protocol

from hil.bus import BusSpec
from hil.bus_server import RemoteBusServer
from hil.supervisor import Child, Supervisor


class ManagedBus(Protocol):
    child: Child | None

    def start(self) -> str: ...

    def spec(self) -> BusSpec: ...

    def stop(self) -> None: ...

    def alive(self) -> bool: ...


class MeshChannel:
    """A private directory (mode 0700) that the ``emb-mesh`` nodes of one run share."""

    child: Child | None = None

    def __init__(self, supervisor: Supervisor | None = None) -> None:
        self.path: str | None = None

    def start(self) -> str:
        self.path = tempfile.mkdtemp(prefix="emb-hil-mesh-")
        return self.path

    def spec(self) -> BusSpec:
        if self.path is None:
            raise RuntimeError("mesh channel not started")
        return BusSpec(interface="emb-mesh", channel=self.path)

    def stop(self) -> None:
        if self.path is not None:
            shutil.rmtree(self.path, ignore_errors=True)

    def alive(self) -> bool:
        return True  # no process that could die

    def __enter__(self) -> MeshChannel:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


MANAGED_BUSES: dict[str, type] = {"remote": RemoteBusServer, "emb-mesh": MeshChannel}


def start_managed_bus(spec: BusSpec, supervisor: Supervisor) -> ManagedBus:
    """Start the bus ``spec`` names (``spec.needs_managed_bus`` must be true)."""
    manager = MANAGED_BUSES[spec.interface](supervisor)
    manager.start()
    return manager
