"""emb-mesh owns what it deletes: a channel directory's other files are never touched,
its own lock goes when the last node leaves, an unusable channel is refused up front."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
from pathlib import Path

import pytest

import can
from firmware_model.errors import InputError
from hil.bus.managed import RUN_LOCK_NAME
from hil.bus.mesh import MeshBus, check_channel
from hil.bus.mesh_wire import LOCK_NAME
from hil.bus.selection import BusSpec, open_bus

REPO = Path(__file__).resolve().parents[3]


def _dead_pid() -> int:
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait(30)
    return child.pid


def _snapshot(directory: Path) -> dict[str, bytes | str]:
    """Every entry's name with its content (sockets: their kind)."""
    out: dict[str, bytes | str] = {}
    for entry in sorted(directory.iterdir()):
        out[entry.name] = "socket" if entry.is_socket() else entry.read_bytes()
    return out


def _user_files(directory: Path) -> None:
    """What a user may keep in a directory: names that look like a mesh's among them."""
    (directory / "notes.sock").write_text("my notes\n")
    (directory / "notes.filters").write_text("my filters\n")
    (directory / ".lock").write_text("my lock\n")
    dead = _dead_pid()
    # a mesh node's name, but a regular file: not a socket, so not a node's
    (directory / f"emb-mesh-{dead}-0.sock").write_text("not a socket\n")
    (directory / f"emb-mesh-{dead}-0.filters").write_text("kept with it\n")
    # a real unix socket nobody listens on, not named as a node: not ours either
    user_sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    user_sock.bind(str(directory / "app.sock"))
    user_sock.close()


def emb_hil(*args: str, timeout: float = 120.0) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "hil.cli", *args], check=False,
                          capture_output=True, text=True, timeout=timeout, cwd=REPO)


def test_a_users_files_survive_nodes_joining_and_leaving(tmp_path):
    _user_files(tmp_path)
    before = _snapshot(tmp_path)
    with MeshBus(tmp_path) as a, MeshBus(tmp_path) as b:
        assert b.peer_count == 1  # the user's sockets are no nodes: only a
        b.send(can.Message(arbitration_id=0x123, is_extended_id=False, data=b"\x01"))
        assert a.recv(2.0).arbitration_id == 0x123 and a.peer_count == 1
    assert _snapshot(tmp_path) == before  # names and contents, and no lock left


def test_a_dead_nodes_socket_is_swept_and_nothing_else(tmp_path):
    _user_files(tmp_path)
    before = _snapshot(tmp_path)
    victim = subprocess.Popen(
        [sys.executable, "-c",
         ("import sys, time; from hil.bus.mesh import MeshBus\n"
          f"bus = MeshBus({str(tmp_path)!r}, can_filters=[{{'can_id': 1, 'can_mask': 0x7FF}}])\n"
          "print('READY', flush=True); time.sleep(60)")],
        stdout=subprocess.PIPE, text=True, cwd=REPO)
    try:
        assert victim.stdout.readline().strip() == "READY"
        node_files = {p.name for p in tmp_path.iterdir()} - set(before)
        assert any(n.startswith(f"emb-mesh-{victim.pid}-") for n in node_files)
        os.kill(victim.pid, signal.SIGKILL)
        victim.wait(10)
    finally:
        if victim.poll() is None:
            victim.kill()
            victim.wait(10)
    with MeshBus(tmp_path) as bus:
        assert bus.peer_count == 0
    assert _snapshot(tmp_path) == before  # its socket, sidecar and the lock: gone


def test_the_root_and_unusable_directories_are_refused_before_anything_is_made(tmp_path):
    for bad, why in (("/", "filesystem root"), (str(tmp_path / "file" / "sub"), "not a directory")):
        (tmp_path / "file").write_text("x")
        with pytest.raises(ValueError, match=why):
            check_channel(bad)
        with pytest.raises(InputError, match=why):
            open_bus(BusSpec(interface="emb-mesh", channel=bad))
    locked = tmp_path / "ro"
    locked.mkdir(mode=0o500)
    try:
        with pytest.raises(InputError, match="not writable"):
            open_bus(BusSpec(interface="emb-mesh", channel=str(locked)))
        assert list(locked.iterdir()) == []
    finally:
        locked.chmod(0o700)
    assert not Path("/", LOCK_NAME).exists() and not Path("/", ".lock").exists()


def test_a_run_leaves_a_users_channel_directory_as_it_found_it(tmp_path):
    _user_files(tmp_path)
    before = _snapshot(tmp_path)
    proc = emb_hil("run", "--scenario", "step", "--duration", "0.1", "--channel",
                   str(tmp_path), "--quiet", timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert _snapshot(tmp_path) == before


def test_a_run_on_a_new_directory_removes_what_it_made(tmp_path):
    chan = tmp_path / "a" / "b"
    proc = emb_hil("run", "--scenario", "step", "--duration", "0.1", "--channel",
                   str(chan), "--quiet", timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert list(tmp_path.iterdir()) == []


def test_a_run_refuses_the_root_and_an_unwritable_channel_in_one_line(tmp_path):
    proc = emb_hil("run", "--scenario", "step", "--duration", "0.1", "--channel", "/",
                   timeout=60)
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0 and "filesystem root" in proc.stderr
    assert "Traceback" not in proc.stderr
    for name in (".lock", LOCK_NAME, RUN_LOCK_NAME):
        assert not Path("/", name).exists()
    locked = tmp_path / "ro"
    locked.mkdir(mode=0o500)
    try:
        proc = emb_hil("run", "--scenario", "step", "--duration", "0.1", "--channel",
                       str(locked), timeout=60)
        assert proc.returncode == 2
        assert proc.stderr.strip().count("\n") == 0 and "not writable" in proc.stderr
        assert list(locked.iterdir()) == []
    finally:
        locked.chmod(0o700)
