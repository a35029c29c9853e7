"""The bus a command owns when no ``--channel`` is given, keyed by interface name.

``remote``    a python-can-remote server child on 127.0.0.1 (:mod:`hil.bus.server`);
``emb-mesh``  a fresh private directory for :mod:`hil.bus.mesh` (no process at all),
              removed again at the end.

Each manager has ``start()``, ``spec()`` (the :class:`~hil.bus.selection.BusSpec` the nodes
open), ``stop()`` (idempotent), ``alive()`` and ``child`` (its process, or None), and is
a context manager.
"""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path
from typing import Protocol

from hil.bus.selection import BusSpec
from hil.bus.server import RemoteBusServer
from hil.process.leftovers import pid_alive, sweep
from hil.process.supervisor import Child, Supervisor


class ManagedBus(Protocol):
    child: Child | None

    def start(self) -> str: ...

    def spec(self) -> BusSpec: ...

    def stop(self) -> None: ...

    def alive(self) -> bool: ...


MESH_PREFIX = "emb-hil-mesh-"


def _has_live_node(directory: Path) -> bool:
    """True when a process that owns one of the node sockets (``PID-N.sock``) still
    exists. Never connects: a probe connection would look like a node that joins and
    leaves to the live ones."""
    for sock_path in directory.glob("*.sock"):
        pid_text = sock_path.name.split("-", 1)[0]
        if not pid_text.isdigit() or pid_alive(int(pid_text)):
            return True  # alive, or not ours to judge
    return False


def sweep_stale_meshes(root: str | None = None, now_s: float | None = None) -> list[Path]:
    """Remove mesh directories left by runs that were killed with SIGKILL (their own
    cleanup never ran): older than ``hil.process.leftovers.STALE_AFTER_S`` and no process of their node
    sockets alive (:func:`hil.process.leftovers.sweep`). Returns what was removed."""
    return sweep(MESH_PREFIX, _has_live_node, root, now_s)


class MeshChannel:
    """A private directory (mode 0700) that the ``emb-mesh`` nodes of one run share.

    ``start`` first sweeps the leftovers of killed runs (:func:`sweep_stale_meshes`)."""

    child: Child | None = None

    def __init__(self, supervisor: Supervisor | None = None) -> None:
        self.path: str | None = None

    def start(self) -> str:
        sweep_stale_meshes()
        self.path = tempfile.mkdtemp(prefix=MESH_PREFIX)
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
