"""The channel directory of an emb-mesh bus: checked before use, locked while nodes join.

:func:`check_channel` refuses, before anything is created, the filesystem root, a
path that is not a directory, a directory of another user or one its owner cannot
write and search. :func:`channel_lock` holds the join lock (``.emb-mesh.lock``) that
the nodes of :class:`hil.bus.mesh.MeshBus` take while they join and leave; the last
node leaving removes it, and only when it is the empty regular file emb-mesh made
(:func:`own_lock_file`).
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import stat
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from hil.bus.mesh_wire import LOCK_NAME, SOCKET_PATH_MAX


def check_channel(channel: Any) -> Path:
    """The channel directory ``channel``, checked before anything is created in it:
    ValueError (one line) for the filesystem root, a path that is not a directory, a
    directory of another user or one its owner cannot write and search. A directory
    that does not exist yet is checked at its nearest existing ancestor."""
    if not channel:
        raise ValueError("emb-mesh needs a channel: a directory shared by the nodes")
    path = Path(str(channel))
    if len(os.fsencode(path / f"emb-mesh-{os.getpid()}-0.sock")) > SOCKET_PATH_MAX:
        raise ValueError(f"emb-mesh channel {path}: path too long for a unix socket")
    resolved = path.resolve()
    if resolved == Path(resolved.anchor):
        raise ValueError(f"emb-mesh channel {path}: the filesystem root is no channel "
                         "directory (give a directory of its own)")
    probe = resolved
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    try:
        st = probe.stat()
    except OSError as err:
        raise ValueError(f"emb-mesh channel {path}: {err.strerror}") from err
    if not stat.S_ISDIR(st.st_mode):
        raise ValueError(f"emb-mesh channel {path}: {probe} is not a directory")
    if probe == resolved and st.st_uid != os.getuid():
        raise ValueError(f"emb-mesh channel {path}: owned by another user (uid {st.st_uid})")
    if (probe == resolved and st.st_mode & 0o300 != 0o300) or not os.access(probe, os.W_OK | os.X_OK):
        raise ValueError(f"emb-mesh channel {path}: {probe} is not writable")
    return path


@contextlib.contextmanager
def channel_lock(directory: Path, create: bool = True) -> Iterator[Path | None]:
    """Hold the channel's join lock (``flock`` on ``.emb-mesh.lock``). The file may be
    removed by the last node leaving (under the lock): a lock taken on a file that is no
    longer the one at the path is taken again on the new one. ``create=False`` (a node
    leaving): no lock file means no other node; yields None and creates nothing (the
    directory may be being removed)."""
    path = directory / LOCK_NAME
    while True:
        try:
            fd = os.open(path, os.O_RDWR | os.O_CLOEXEC | (os.O_CREAT if create else 0), 0o600)
        except FileNotFoundError:
            if create:
                raise
            yield None
            return
        try:
            fcntl.flock(fd, fcntl.LOCK_EX)
            try:
                same = os.stat(path).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if same:
                yield path
                return
        finally:
            os.close(fd)


def own_lock_file(path: Path) -> bool:
    """The join lock as emb-mesh makes it: an empty regular file (one with content is
    someone's file of that name: never removed)."""
    try:
        st = path.lstat()
    except OSError:
        return False
    return stat.S_ISREG(st.st_mode) and st.st_size == 0
