"""The fault-injecting bus wrapper over real python-can virtual buses."""

from __future__ import annotations

import itertools

import can
import pytest

from firmware_model.errors import InputError
from firmware_model.com_contract import frame_ids
from hil.faults.spec import FaultPlan, parse_fault_spec
from hil.faults.injector import FaultInjectingBus, wrap_bus

_channels = itertools.count()


class FakeClock:
    """An injectable clock (seconds); the tests advance it explicitly."""

    def __init__(self) -> None:
        self.now_s = 100.0

    def __call__(self) -> float:
        return self.now_s


def bus_pair(spec: str, **kwargs: object) -> tuple[FaultInjectingBus, can.BusABC]:
    channel = f"faults-test-{next(_channels)}"
    tx = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    rx = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    return FaultInjectingBus(tx, spec, **kwargs), rx  # type: ignore[arg-type]


def frame(ident: int, i: int, dlc: int = 4) -> can.Message:
    data = bytes([0xA5, i & 0x0F] + [(i * 7 + k) & 0xFF for k in range(dlc - 2)])
    return can.Message(arbitration_id=ident, is_extended_id=False, data=data)


def drain(bus: can.BusABC) -> list[can.Message]:
    out = []
    while (msg := bus.recv(0)) is not None:
        out.append(msg)
    return out


def run(spec: str, n: int = 200, ident: int = 0x0B0, **kwargs: object) -> tuple[list[can.Message], FaultInjectingBus]:
    wrapped, rx = bus_pair(spec, **kwargs)
    try:
        for i in range(n):
            wrapped.send(frame(ident, i))
        return drain(rx), wrapped
    finally:
        wrapped.shutdown()
        rx.shutdown()


def test_drop_window_drops_exactly_the_frames_from_start_for_count() -> None:
    got, bus = run("drop@CORNER_ClampForce:start=10,count=5", n=30)
    seq = [m.data[2] for m in got]
    expected = [(i * 7) & 0xFF for i in range(30) if not 10 <= i < 15]
    assert seq == expected
    assert [e.frame_index for e in bus.events] == list(range(10, 15))


def test_drop_only_touches_the_named_frames() -> None:
    wrapped, rx = bus_pair("drop@0x0B0")
    wrapped.send(frame(0x0B0, 1))
    wrapped.send(frame(0x0A0, 2))
    got = drain(rx)
    wrapped.shutdown()
    rx.shutdown()
    assert [m.arbitration_id for m in got] == [0x0A0]


def test_drop_probability_matches_rate_within_binomial_bounds() -> None:
    n, p = 20_000, 0.1
    got, _ = run(f"seed=3; drop:p={p}", n=n)
    dropped = n - len(got)
    sigma = (n * p * (1 - p)) ** 0.5
    assert abs(dropped - n * p) < 5 * sigma


def test_drop_bursts_have_the_given_length() -> None:
    got, bus = run("seed=1; drop:p=0.02,burst=7", n=5_000)
    idx = [e.frame_index for e in bus.events]
    runs, length = [], 1
    for a, b in zip(idx, idx[1:]):
        if b == a + 1:
            length += 1
        else:
            runs.append(length)
            length = 1
    runs.append(length)
    assert runs and all(r % 7 == 0 for r in runs)  # adjacent bursts can touch
    assert 5_000 - len(got) == len(idx)


def test_same_seed_same_fault_sequence_other_seed_other_sequence() -> None:
    spec = "drop:p=0.2; flip:bits=2,p=0.3; delay:ms=0"
    a, _ = run(spec, seed=11)
    b, _ = run(spec, seed=11)
    c, _ = run(spec, seed=12)
    key = [bytes(m.data) for m in a]
    assert key == [bytes(m.data) for m in b]
    assert key != [bytes(m.data) for m in c]


def test_flip_changes_exactly_k_bits_and_keeps_dlc() -> None:
    got, bus = run("seed=5; flip@0x0C0:bits=3", n=50, ident=0x0C0)
    sent = [frame(0x0C0, i) for i in range(50)]
    for s, r in zip(sent, got):
        diff = int.from_bytes(bytes(a ^ b for a, b in zip(s.data, r.data)), "little")
        assert bin(diff).count("1") == 3
        assert r.dlc == s.dlc
    assert all(e.action == "flip" for e in bus.events)


def test_flip_fixed_positions() -> None:
    got, _ = run("flip:pos=0+15", n=1)
    sent = frame(0x0B0, 0)
    assert got[0].data[0] == sent.data[0] ^ 0x01
    assert got[0].data[1] == sent.data[1] ^ 0x80


def test_delay_holds_frames_until_due_on_the_bus_clock() -> None:
    clock = FakeClock()
    wrapped, rx = bus_pair("delay@0x0A0:ms=3", clock=clock)
    wrapped.send(frame(0x0A0, 0))
    wrapped.send(frame(0x0B0, 1))  # not delayed
    assert [m.arbitration_id for m in drain(rx)] == [0x0B0]
    clock.now_s += 0.002
    wrapped.flush_pending()
    assert drain(rx) == []
    clock.now_s += 0.0015
    wrapped.flush_pending()
    assert [m.data[1] for m in drain(rx)] == [0]
    wrapped.shutdown()
    rx.shutdown()


def test_delay_jitter_beyond_the_period_reorders_frames() -> None:
    clock = FakeClock()
    wrapped, rx = bus_pair("seed=2; delay:ms=1,jitter=5", clock=clock)
    for i in range(100):
        wrapped.send(frame(0x0B0, i))
        clock.now_s += 0.001
    clock.now_s += 1.0
    wrapped.flush_pending()
    order = [m.data[2] for m in drain(rx)]
    wrapped.shutdown()
    rx.shutdown()
    assert sorted(order) == sorted((i * 7) & 0xFF for i in range(100))
    assert order != [(i * 7) & 0xFF for i in range(100)]


def test_recv_with_timeout_waits_for_a_delayed_received_frame() -> None:
    channel = f"faults-test-{next(_channels)}"
    tx = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    inner = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    rx = FaultInjectingBus(inner, "delay:ms=20,dir=rx")
    tx.send(frame(0x0B0, 3))
    assert rx.recv(0) is None  # held back
    msg = rx.recv(2.0)
    tx.shutdown()
    rx.shutdown()
    assert msg is not None and msg.data[1] == 3


def test_counter_repeat_resends_the_first_affected_frame_verbatim() -> None:
    got, _ = run("counter:mode=repeat,start=3,count=4", n=10)
    data = [bytes(m.data) for m in got]
    sent = [bytes(frame(0x0B0, i).data) for i in range(10)]
    assert data[:4] == sent[:4]
    assert data[4:7] == [sent[3]] * 3
    assert data[7:] == sent[7:]


def test_babble_is_bounded_in_count() -> None:
    got, bus = run("seed=4; babble@0x0B0:id=0x001,n=20,max=300", n=100)
    babble = [m for m in got if m.arbitration_id == 0x001]
    assert len(babble) == 300
    assert len(got) == 100 + 300
    assert bus.fault_stats()[0]["babble_frames"] == 300


def test_babble_is_bounded_in_time() -> None:
    clock = FakeClock()
    wrapped, rx = bus_pair("babble:n=5,s=0.0105", clock=clock)
    for i in range(100):
        wrapped.send(frame(0x0B0, i))
        clock.now_s += 0.001
    got = drain(rx)
    wrapped.shutdown()
    rx.shutdown()
    assert len([m for m in got if m.arbitration_id == 0]) == 5 * 11  # sends at t = 0 .. 10 ms


def test_rx_direction_faults_what_the_node_receives_not_what_it_sends() -> None:
    channel = f"faults-test-{next(_channels)}"
    peer = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    node = FaultInjectingBus(
        can.Bus(interface="virtual", channel=channel, receive_own_messages=False), "drop:dir=rx"
    )
    node.send(frame(0x0A0, 1))
    peer.send(frame(0x0B0, 2))
    assert [m.arbitration_id for m in drain(peer)] == [0x0A0]
    assert node.recv(0.05) is None
    node.shutdown()
    peer.shutdown()


def test_rx_exempt_frames_pass_untouched_and_count_in_no_fault() -> None:
    """A frame a node takes only as its lockstep clock: no receive fault touches it."""
    channel = f"faults-test-{next(_channels)}"
    peer = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    node = FaultInjectingBus(
        can.Bus(interface="virtual", channel=channel, receive_own_messages=False),
        "seed=1; flip:dir=rx,p=1", rx_exempt=(0x0C0,))
    try:
        sent = [frame(0x0C0, 1, 8), frame(0x180, 2, 8), frame(0x0C0, 3, 8)]
        for msg in sent:
            peer.send(msg)
        got = [node.recv(0.5) for _ in sent]
        assert [m.arbitration_id for m in got] == [0x0C0, 0x180, 0x0C0]  # arrival order
        assert bytes(got[0].data) == bytes(sent[0].data) == bytes(got[0].data)
        assert bytes(got[2].data) == bytes(sent[2].data)
        assert bytes(got[1].data) != bytes(sent[1].data)  # the fault still acts on the rest
        assert node.fault_stats()[0]["matched"] == 1  # the exempt frames are not counted
    finally:
        node.shutdown()
        peer.shutdown()


def test_shutdown_shuts_the_inner_bus_and_counts_pending_frames() -> None:
    clock = FakeClock()
    wrapped, rx = bus_pair("delay:ms=50", clock=clock)
    wrapped.send(frame(0x0B0, 0))
    wrapped.shutdown()
    rx.shutdown()
    assert wrapped.pending_dropped == 1
    with pytest.raises(can.CanOperationError):
        wrapped.inner.send(frame(0x0B0, 1))


def test_wrap_bus_without_faults_returns_the_bus_itself() -> None:
    bus = can.Bus(interface="virtual", channel="faults-none", receive_own_messages=False)
    assert wrap_bus(bus, None) is bus
    assert wrap_bus(bus, FaultPlan()) is bus
    bus.shutdown()


def test_spec_describe_parses_back_to_the_same_plan() -> None:
    text = (
        "seed=9; drop@CORNER_ClampForce+ECU_VoltageCmd:p=0.5,burst=3,start=7;"
        "delay:ms=2,jitter=0.5,dir=rx; flip@0x0C0:pos=1+9; counter:mode=skip,by=3;"
        "babble:id=0x010,n=3,max=50,s=1; stuck@0x0B0:byte=2,len=2,value=1234,count=9"
    )
    plan = parse_fault_spec(text)
    assert parse_fault_spec(plan.describe()) == plan
    assert plan.seed == 9 and len(plan.faults) == 6
    assert plan.faults[0].frame_ids == {frame_ids()["CORNER_ClampForce"], 0x0A0}


@pytest.mark.parametrize(
    "spec, fragment",
    [
        ("", "empty fault specification"),
        ("explode", "unknown fault kind"),
        ("drop@0x900", "outside the 11-bit range"),
        ("drop@Nope", "neither a number nor a frame name"),
        ("drop:p=1.5", "out of range"),
        ("drop:p=abc", "not a number"),
        ("drop:bits=3", "has no parameter"),
        ("drop:p", "not KEY=VALUE"),
        ("drop:p=0.1,p=0.2", "given twice"),
        ("drop:start=1,start=2", "given twice"),
        ("flip:bits=2,pos=3", "either bits= or pos="),
        ("flip:pos=3+3", "repeats a bit position"),
        ("counter:mode=wobble", "unknown"),
        ("stuck:byte=7,len=2", "beyond byte 7"),
        ("stuck:len=1,value=256", "does not fit"),
        ("seed=1;seed=2", "seed given twice"),
        ("seed=1", "no fault given"),
        ("drop;;flip", "empty item"),
        ("drop\nflip", "line breaks"),
        ("delay:dir=up", "dir="),
    ],
)
def test_bad_spec_is_a_one_line_input_error(spec: str, fragment: str) -> None:
    with pytest.raises(InputError) as info:
        parse_fault_spec(spec)
    message = str(info.value)
    assert fragment in message
    assert "\n" not in message and message.startswith("--fault ")


def test_wrapper_works_over_python_can_remote_across_a_real_server(tmp_path) -> None:  # noqa: ANN001
    from hil.bus.selection import close_bus, open_bus
    from hil.bus.server import RemoteBusServer
    from hil.process.supervisor import Supervisor

    with Supervisor(tmp_path) as sup, RemoteBusServer(sup) as server:
        sender = FaultInjectingBus(open_bus(server.spec()), "drop@0x0B0:start=2,count=3")
        receiver = open_bus(server.spec())
        try:
            for i in range(8):
                sender.send(frame(0x0B0, i))
            got = []
            while len(got) < 5 and (msg := receiver.recv(2.0)) is not None:
                got.append(msg.data[1])
            assert got == [0, 1, 5, 6, 7]
            assert receiver.recv(0.2) is None
        finally:
            close_bus(sender)
            close_bus(receiver)
