"""emb-mesh: the serverless unix-socket bus, between real processes, through python-can."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import can
import pytest

from firmware_model.errors import InputError
from hil.bus.selection import BusSpec, close_bus, id_filters, open_bus
from hil.bus.managed import MeshChannel
from hil.bus import mesh as meshbus
from hil.bus.mesh import MeshBus


def _child(code: str, channel: Path) -> subprocess.Popen:
    """A separate Python process running ``code`` with ``bus`` open on ``channel``;
    it prints READY once joined."""
    prelude = (
        "import sys, time, can\n"
        f"bus = can.Bus(interface='emb-mesh', channel={str(channel)!r})\n"
        "print('READY', flush=True)\n"
    )
    return subprocess.Popen([sys.executable, "-c", prelude + textwrap.dedent(code)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _ready(proc: subprocess.Popen) -> None:
    assert proc.stdout is not None and proc.stdout.readline().strip() == "READY", proc.stderr


def _msg(ident: int, data: bytes = b"", **kw) -> can.Message:
    return can.Message(arbitration_id=ident, data=data, is_extended_id=kw.pop("ext", False), **kw)


def test_frames_cross_processes_in_order_with_every_field(tmp_path):
    echo = _child("""
        n = 0
        while n < 4:
            m = bus.recv(10)
            bus.send(m)  # send it back unchanged
            n += 1
        bus.shutdown()
    """, tmp_path)
    _ready(echo)
    bus = can.Bus(interface="emb-mesh", channel=str(tmp_path))
    try:
        sent = [_msg(0x0A0, b"\x01\x02\x03\x04"), _msg(0x1ABCDE, b"\xff", ext=True),
                _msg(0x123, is_remote_frame=True, dlc=3),
                _msg(0x321, bytes(range(12)), is_fd=True, bitrate_switch=True)]
        t_before = time.time()
        for m in sent:
            bus.send(m)
        got = [bus.recv(10) for _ in sent]
        t_after = time.time()
        for a, b in zip(sent, got):
            assert b is not None and b.equals(a, timestamp_delta=None, check_channel=False)
            assert t_before - 1e-3 <= b.timestamp <= t_after + 1e-3  # the echo's send time
        assert echo.wait(10) == 0
    finally:
        bus.shutdown()


def test_a_frame_is_stamped_when_sent_the_same_at_every_receiver_however_late_it_is_read(tmp_path):
    """The stamp is the frame's time on the bus (as a CAN controller's hardware stamp),
    not the moment a receiver happened to read it: a recorder that reads in batches
    logs the times a recorder woken by every frame would."""
    with MeshBus(tmp_path) as early, MeshBus(tmp_path) as late, MeshBus(tmp_path) as tx:
        before = time.time()
        tx.send(_msg(0x0A0, b"\x01"))
        after = time.time()
        now_read = early.recv(5)
        time.sleep(0.3)  # the other receiver reads 0.3 s later
        later_read = late.recv(5)
        assert now_read is not None and later_read is not None
        assert before - 1e-3 <= now_read.timestamp <= after + 1e-3
        assert abs(later_read.timestamp - now_read.timestamp) < 1e-3  # not 0.3 s later
        tx.send(_msg(0x0A1, b"\x02"))
        time.sleep(0.05)
        second = late.recv(5)
        assert second is not None and second.timestamp >= later_read.timestamp


def test_a_frame_sent_before_the_last_delivered_one_is_not_stamped_earlier(tmp_path):
    """A write still under way while the receiver read its other peers can deliver a
    frame sent a little before the last one delivered: its stamp is clamped."""
    with MeshBus(tmp_path) as bus:
        t = time.monotonic()
        first = bus._stamp(t)
        assert bus._stamp(t - 5e-6) == first  # sent 5 us earlier, delivered after
        # a wall-clock stamp (about 1.8e9 s) is a double: 0.24 us apart
        assert bus._stamp(t + 1e-3) - first == pytest.approx(1e-3, abs=1e-6)


def test_the_wall_clock_offset_comes_from_its_tightest_reading():
    """A reading whose process was preempted between its clock reads is not used."""
    monotonic = iter([10.0, 10.004, 20.0, 20.000002, 30.0, 30.001]).__next__
    wall = iter([1000.004, 1010.000001, 1020.0]).__next__  # 990.002, 990.0, 989.9995
    offset = meshbus._wall_minus_monotonic_s(3, monotonic, wall)
    assert offset == pytest.approx(1010.000001 - 20.000001, abs=1e-9)  # the second reading


def test_sender_honours_the_receivers_filters_and_own_frames_only_on_request(tmp_path):
    with MeshBus(tmp_path, can_filters=id_filters([0x0A0])) as rx, \
            MeshBus(tmp_path, receive_own_messages=True) as tx:
        tx.recv(0.05)  # reads rx's hello (its filters)
        tx.send(_msg(0x0B0, b"\x01"))
        tx.send(_msg(0x0A0, b"\x02"))
        got = rx.recv(2.0)
        assert got is not None and got.arbitration_id == 0x0A0
        assert rx.recv(0.05) is None and rx.rx_frames == 1  # 0x0B0 never left tx
        own = [tx.recv(0.05), tx.recv(0.05)]
        assert [m.arbitration_id for m in own] == [0x0B0, 0x0A0] and not own[0].is_rx
        assert rx.recv(0.0) is None


def test_set_filters_after_construction_reaches_the_senders(tmp_path):
    with MeshBus(tmp_path) as rx, MeshBus(tmp_path) as tx:
        rx.set_filters(id_filters([0x0C0]))  # unlike python-can-remote, this works
        tx.recv(0.05)
        for ident in (0x0B0, 0x0C0, 0x0B0):
            tx.send(_msg(ident))
        assert rx.recv(2.0).arbitration_id == 0x0C0
        assert rx.recv(0.05) is None and rx.rx_frames == 1


def test_a_late_joiner_is_heard_and_hears_the_next_frame(tmp_path):
    with MeshBus(tmp_path) as early:
        assert early.peer_count == 0
        with MeshBus(tmp_path) as late:
            early.send(_msg(0x100, b"\x05"))  # early accepts late's connection first
            assert late.recv(2.0).data == bytearray(b"\x05")
            late.send(_msg(0x101))
            assert early.recv(2.0).arbitration_id == 0x101
        early.send(_msg(0x102))  # late left: no error
        assert early.recv(0.05) is None and early.peer_count == 0


def test_a_killed_node_leaves_and_its_socket_file_is_cleared(tmp_path):
    victim = _child("time.sleep(60)", tmp_path)
    _ready(victim)
    assert len(list(tmp_path.glob("*.sock"))) == 1
    os.kill(victim.pid, signal.SIGKILL)
    victim.wait(10)
    with MeshBus(tmp_path) as bus:
        assert bus.peer_count == 0  # the dead node's file: refused, removed
        assert len(list(tmp_path.glob("*.sock"))) == 1
        bus.send(_msg(0x0A0))


def test_a_receiver_that_never_reads_costs_bounded_memory_and_counted_overruns(tmp_path):
    with MeshBus(tmp_path) as _sleeper, MeshBus(tmp_path, max_pending_frames=500) as tx:
        t0 = time.monotonic()
        for i in range(100_000):
            tx.send(_msg(0x7FF, i.to_bytes(4, "little")))  # never blocks
        assert time.monotonic() - t0 < 60
        (peer,) = tx._peers.values()
        assert len(peer.tx) <= 500 * 20  # queue bounded: 500 records of 20 bytes
        assert tx.overrun_frames + 500 + 300 >= 100_000  # the rest dropped (kernel: ~280)
        assert tx.overrun_frames > 90_000
        kept = 100_000 - tx.overrun_frames
        got = 0
        while _sleeper.recv(0.2) is not None:
            got += 1
            tx.recv(0.0)  # lets tx push its queue
        assert got == kept  # what was not dropped arrives, none twice


def test_a_recorder_sees_every_answer_after_its_cause(tmp_path):
    """A pings, B answers, C records everything: in C's order every answer k comes
    after ping k (a shared bus's order), although they reach C on two sockets, and
    C's stamps never go back (a log must not)."""
    recorder = _child("""
        order = []
        last = 0.0
        while len(order) < 600:
            m = bus.recv(10)
            if m is None:
                break
            assert m.timestamp >= last, (m.timestamp, last)
            last = m.timestamp
            order.append((m.arbitration_id, m.data[0] | m.data[1] << 8))
        pings = [k for i, k in order if i == 0x10]
        seen = set()
        bad = 0
        for ident, k in order:
            if ident == 0x10:
                seen.add(k)
            elif k not in seen:
                bad += 1
        print(len(order), bad, flush=True)
        bus.shutdown()
    """, tmp_path)
    _ready(recorder)
    answerer = _child("""
        bus.set_filters([{"can_id": 0x10, "can_mask": 0x7FF, "extended": False}])
        for _ in range(300):
            m = bus.recv(10)
            bus.send(can.Message(arbitration_id=0x20, data=m.data, is_extended_id=False))
        bus.shutdown()
    """, tmp_path)
    _ready(answerer)
    with MeshBus(tmp_path, can_filters=id_filters([0x20])) as pinger:
        pinger.recv(0.1)  # hellos
        for k in range(300):
            pinger.send(_msg(0x10, k.to_bytes(2, "little")))
            assert pinger.recv(10) is not None
    out, err = recorder.communicate(timeout=30)
    assert answerer.wait(10) == 0
    assert out.split() == ["600", "0"], err


def test_python_cans_own_logger_records_from_the_mesh(tmp_path):
    log = tmp_path / "out.asc"
    chan = tmp_path / "bus"
    logger = subprocess.Popen([sys.executable, "-m", "can.logger", "-i", "emb-mesh", "-c",
                               str(chan), "-f", str(log)], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 30
        while not list(chan.glob("*.sock")) if chan.exists() else True:
            assert time.monotonic() < deadline and logger.poll() is None, logger.stderr
            time.sleep(0.05)
        with MeshBus(chan) as bus:
            for k in range(10):
                bus.send(_msg(0x0B0, bytes([k, 0, 0, 0])))
            time.sleep(0.5)
    finally:
        logger.send_signal(signal.SIGINT)
        logger.wait(20)
    frames = list(can.LogReader(str(log)))
    assert [f.data[0] for f in frames] == list(range(10))


def test_managed_channel_is_private_and_removed():
    with MeshChannel() as chan:
        path = Path(chan.path)
        assert (path.stat().st_mode & 0o777) == 0o700
        bus = open_bus(chan.spec())
        close_bus(bus)
    assert not path.exists()


def test_a_channel_too_long_for_a_socket_is_a_one_line_input_error(tmp_path):
    spec = BusSpec(interface="emb-mesh", channel=str(tmp_path / ("x" * 120)))
    with pytest.raises(InputError, match="too long"):
        open_bus(spec)


def test_send_from_one_thread_while_a_notifier_receives_keeps_every_frame_whole(tmp_path):
    """python-can's usual pattern: a Notifier thread receives (and so flushes queued
    bytes) while the main thread sends, into a peer that reads slower than that."""
    import threading

    got: list[int] = []
    with MeshBus(tmp_path) as slow, MeshBus(tmp_path, max_pending_frames=100_000) as bus:
        def read_slowly() -> None:
            while (m := slow.recv(1.0)) is not None:
                got.append(int.from_bytes(m.data, "little"))
                if len(got) % 64 == 0:
                    time.sleep(0.001)

        reader_thread = threading.Thread(target=read_slowly)
        reader_thread.start()
        notifier = can.Notifier(bus, [can.BufferedReader()], timeout=0.001)
        try:
            for i in range(30_000):
                bus.send(_msg(0x123, i.to_bytes(4, "little")))
        finally:
            reader_thread.join(60)
            notifier.stop()
    assert bus.overrun_frames == 0
    assert got == list(range(30_000))  # none lost, torn or reordered


def test_leftovers_of_killed_runs_are_swept_live_and_young_meshes_kept(tmp_path):
    from hil.process.leftovers import STALE_AFTER_S
    from hil.bus.managed import MESH_MARKER, MESH_PREFIX, sweep_stale_meshes

    dead, live, young = (tmp_path / f"{MESH_PREFIX}{n}" for n in ("dead", "live", "young"))
    for d in (dead, live, young):
        d.mkdir()
        (d / MESH_MARKER).write_text("1\n")  # made by MeshChannel
    victim = _child("time.sleep(60)", dead)  # a node of a run killed with -9
    _ready(victim)
    os.kill(victim.pid, signal.SIGKILL)
    victim.wait(10)
    with MeshBus(live) as node, MeshBus(live) as peer:
        node.send(_msg(0x100))
        assert peer.recv(2.0) is not None
        old = time.time() - STALE_AFTER_S - 60
        for d in (dead, live):
            os.utime(d, (old, old))
        removed = sweep_stale_meshes(str(tmp_path))
        assert removed == [dead] and live.exists() and young.exists()
        node.send(_msg(0x101))  # the sweep did not disturb the live mesh
        assert peer.recv(2.0).arbitration_id == 0x101 and node.peer_count == 1


def test_a_node_that_connects_and_dies_before_it_is_taken_costs_nothing(tmp_path):
    with MeshBus(tmp_path) as bus, MeshBus(tmp_path) as other:
        ghost = _child("", tmp_path)  # joins (connects to both), prints READY, exits
        _ready(ghost)
        assert ghost.wait(10) == 0
        bus.send(_msg(0x0A0))  # takes the ghost's connection: its hello write fails
        assert other.recv(2.0).arbitration_id == 0x0A0
        assert bus.peer_count == 1 and other.peer_count == 1


def test_recv_keeps_its_timeout_with_descriptors_past_fd_setsize(tmp_path):
    import resource

    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    if hard != resource.RLIM_INFINITY and hard < 1200:
        pytest.skip(f"RLIMIT_NOFILE hard limit {hard} < 1200")
    resource.setrlimit(resource.RLIMIT_NOFILE, (max(soft, 1200), hard))
    spare = [open(os.devnull) for _ in range(1100)]  # noqa: SIM115
    try:
        with MeshBus(tmp_path) as rx, MeshBus(tmp_path) as tx:
            assert rx._listener.fileno() >= 1024
            t0 = time.monotonic()
            assert rx.recv(0.3) is None
            assert 0.25 <= time.monotonic() - t0 < 5  # returned at its timeout, no busy loop
            tx.send(_msg(0x0B0))
            assert rx.recv(2.0).arbitration_id == 0x0B0  # and poll() delivers
    finally:
        for f in spare:
            f.close()
        resource.setrlimit(resource.RLIMIT_NOFILE, (soft, hard))


def test_shutdown_gives_queued_frames_their_way_out(tmp_path):
    import threading

    got: list[int] = []
    with MeshBus(tmp_path) as rx:
        tx = MeshBus(tmp_path)
        for i in range(3000):  # more than the kernel buffer holds: most wait in tx's queue
            tx.send(_msg(0x123, i.to_bytes(2, "little")))
        reader = threading.Thread(target=lambda: got.extend(
            int.from_bytes(m.data, "little") for m in iter(lambda: rx.recv(1.0), None)))
        reader.start()
        tx.shutdown()
        reader.join(30)
    assert got == list(range(3000)) and tx.overrun_frames == 0


def test_a_node_killed_after_joining_just_leaves_its_peers(tmp_path):
    with MeshBus(tmp_path) as bus:
        victim = _child("bus.recv(0.5)\ntime.sleep(60)", tmp_path)
        _ready(victim)
        bus.send(_msg(0x100))  # takes its connection
        assert bus.peer_count == 1
        os.kill(victim.pid, signal.SIGKILL)
        victim.wait(10)
        assert bus.recv(0.2) is None  # reads the closed connection: the node left
        bus.send(_msg(0x101))  # no error
        assert bus.peer_count == 0


def test_shutdown_stops_watching_its_listener(tmp_path):
    bus = MeshBus(tmp_path)
    bus.shutdown()
    assert bus._joins.poll(0) == []  # a closed, still registered fd would report POLLNVAL
