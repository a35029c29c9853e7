"""The bus a command owns when no ``--channel`` is given, keyed by interface name.

``remote``    a python-can-remote server child on 127.0.0.1 (:mod:`hil.bus.server`);
``emb-mesh``  a fresh private directory for :mod:`hil.bus.mesh` (no process at all),
              removed again at the end.

Each manager has ``start()``, ``spec()`` (the :class:`~hil.bus.selection.BusSpec` the nodes
open), ``stop()`` (idempotent), ``alive()`` and ``child`` (its process, or None), and is
a context manager.

A run on a given ``emb-mesh`` channel claims it (:func:`claim_run_channel`): one run
per channel, checked for liveness.
"""

from __future__ import annotations

import fcntl
import json
import os
import shutil
import stat
import tempfile
import time
from pathlib import Path
from typing import Protocol

from firmware_model.errors import InputError
from hil.bus.mesh_wire import node_pid
from hil.bus.selection import BusSpec
from hil.bus.server import RemoteBusServer
from hil.process.leftovers import pid_alive, sweep
from hil.process.signals import deferred_signals
from hil.process.supervisor import Child, Supervisor


class ManagedBus(Protocol):
    child: Child | None

    def start(self) -> str: ...

    def spec(self) -> BusSpec: ...

    def stop(self) -> None: ...

    def alive(self) -> bool: ...


MESH_PREFIX = "emb-hil-mesh-"
#: written into every directory :class:`MeshChannel` makes: the proof that it is ours
MESH_MARKER = ".emb-hil-managed-mesh"


def _has_live_node(directory: Path) -> bool:
    """True (keep it) when the directory is not provably a managed mesh of ours (no
    :data:`MESH_MARKER`), or when a process that owns one of its node sockets
    (``emb-mesh-PID-N.sock``) still exists. Never connects: a probe connection would
    look like a node that joins and leaves to the live ones."""
    if not (directory / MESH_MARKER).is_file():
        return True
    for sock_path in directory.glob("*.sock"):
        pid = node_pid(sock_path)
        if pid is None or pid_alive(pid):
            return True  # alive, or not ours to judge
    return False


def sweep_stale_meshes(root: str | None = None, now_s: float | None = None) -> list[Path]:
    """Remove mesh directories left by runs that were killed with SIGKILL (their own
    cleanup never ran): made by :class:`MeshChannel` (its marker inside), older than ``hil.process.leftovers.STALE_AFTER_S`` and no process of their node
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
        with deferred_signals():  # the directory and its name for stop(), together
            self.path = tempfile.mkdtemp(prefix=MESH_PREFIX)
        (Path(self.path) / MESH_MARKER).write_text(f"{os.getpid()}\n")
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


#: the file in a ``--channel`` directory that says which ``emb-hil run`` drives its loop
RUN_LOCK_NAME = ".emb-hil-run.lock"
_RUN_LOCK_KEY = "emb_hil_run"


def _read_run_lock(fd: int) -> dict | None:
    """The run record in an open run lock: {} when empty, None when not ours."""
    os.lseek(fd, 0, os.SEEK_SET)
    raw = os.read(fd, 4096)
    if not raw.strip():
        return {}
    try:
        record = json.loads(raw)[_RUN_LOCK_KEY]
        return record if isinstance(record, dict) else None
    except (ValueError, KeyError, TypeError):
        return None


class RunChannelClaim:
    """An ``emb-hil run``'s claim on an ``emb-mesh`` channel directory: one run drives
    one bus; loggers, testers and single nodes may still join it.

    The claim is an ``flock`` held, for the run's life, on :data:`RUN_LOCK_NAME` in the
    channel, which also holds the run's pid and start time (UTC) as JSON. Liveness is the
    lock itself: the kernel releases it when the run exits, however (``kill -9``
    included), so a stale file never blocks; a pid read from it can never be a reused
    one. :meth:`release` removes the file (under the lock) and the directories the claim
    created, if they are empty; nothing else in the directory is touched."""

    def __init__(self, directory: Path) -> None:
        self.directory = directory
        self.path = directory / RUN_LOCK_NAME
        self._fd: int | None = None
        self._made: list[Path] = []  # directories created for the claim, deepest last

    def acquire(self) -> RunChannelClaim:
        """Take the claim; InputError (one line) when a live run holds it, or the file at
        its name is not a run lock."""
        missing = [p for p in (self.directory, *self.directory.parents) if not p.exists()]
        for made in reversed(missing):
            try:
                made.mkdir(mode=0o700)
            except FileExistsError:
                continue
            except OSError as err:
                self._remove_made()
                raise InputError(f"--channel {self.directory}: cannot create {made}: "
                                 f"{err.strerror}") from err
            self._made.append(made)
        while True:
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC | os.O_NOFOLLOW,
                             0o600)
            except OSError as err:
                self._remove_made()
                raise InputError(f"--channel {self.directory}: cannot take the run lock "
                                 f"{self.path}: {err.strerror}") from err
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                record = _read_run_lock(fd) or {}
                os.close(fd)
                self._remove_made()
                raise InputError(
                    f"--channel {self.directory}: in use by emb-hil run pid "
                    f"{record.get('pid', '?')} started {record.get('started', '?')} "
                    "(one run per channel; a logger or a single node may still join)"
                ) from None
            try:
                same = os.stat(self.path).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if not same:  # released and removed meanwhile: take the new file
                os.close(fd)
                continue
            if _read_run_lock(fd) is None or not stat.S_ISREG(os.fstat(fd).st_mode):
                os.close(fd)
                self._remove_made()
                raise InputError(f"--channel {self.directory}: {self.path} is not an "
                                 "emb-hil run lock (left as it is)")
            break
        started = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
        body = json.dumps({_RUN_LOCK_KEY: {"pid": os.getpid(), "started": started}})
        os.ftruncate(fd, 0)
        os.pwrite(fd, body.encode() + b"\n", 0)
        self._fd = fd
        return self

    def release(self) -> None:
        """Give the channel back (idempotent)."""
        if self._fd is not None:
            try:
                if os.stat(self.path).st_ino == os.fstat(self._fd).st_ino:
                    os.unlink(self.path)
            except OSError:
                pass
            os.close(self._fd)
            self._fd = None
        self._remove_made()

    def _remove_made(self) -> None:
        for made in reversed(self._made):
            try:
                made.rmdir()  # only when empty: never anything of anyone's
            except OSError:
                break
        self._made = []

    def __enter__(self) -> RunChannelClaim:
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()


def claim_run_channel(spec: BusSpec) -> RunChannelClaim | None:
    """Check an ``emb-mesh`` ``--channel`` for a run and claim it (see
    :class:`RunChannelClaim`); InputError (one line) when the directory is not usable
    (:func:`hil.bus.mesh.check_channel`) or another live run drives it. None for any
    other bus (a managed one is private)."""
    if spec.needs_managed_bus or spec.interface == "config" or spec.interface != "emb-mesh":
        return None
    from hil.bus.mesh import check_channel

    try:
        directory = check_channel(spec.channel)
    except ValueError as err:
        raise InputError(f"--channel: {err}") from None
    return RunChannelClaim(directory).acquire()
