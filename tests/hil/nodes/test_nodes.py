"""Node logic in one process: cycle semantics of corner, ECU and VCU; the runner."""

from __future__ import annotations

import dataclasses
import threading

import pytest

from firmware_model.com_contract import VCU_BRAKE_REQUEST, load_contract
from firmware_model.frames import CanFrame
from firmware_model.scaling import CLAMP_FORCE
from hil.bus.selection import BusSpec, close_bus, id_filters, open_bus
from hil.sim.closed_loop import run_closed_loop
from hil.nodes.base import NodeRunner
from bench.nodes.echo import EchoNode, measure_round_trips
from hil.nodes.factory import NODE_FACTORIES, NodeOptions
from hil.sim.loop_adapter import FullEcuCycle
from hil.nodes.monitor import ID_FORCE, ID_MOTOR, ID_REQUEST, ID_STATUS, ID_VOLTAGE
from hil.scenarios import get_scenario

OPTS = NodeOptions("paper-fig7", duration_s_override=0.15)


def test_vcu_sends_rounded_request_every_tenth_cycle_paced_by_motor_state_frames():
    vcu = NODE_FACTORIES["vcu"](OPTS)
    layout = load_contract().frame(VCU_BRAKE_REQUEST)
    frames = vcu.start()
    for k in range(OPTS.cycles):
        assert vcu.on_frame(CanFrame(ID_VOLTAGE, bytes(4))) == []  # not its clock
        if k % 10 == 0:  # the corner's MotorState of cycle k
            frames += vcu.on_frame(CanFrame(ID_MOTOR, bytes(8)))
    assert vcu.finished and ID_VOLTAGE not in vcu.rx_ids
    scenario = get_scenario("paper-fig7")
    expected = [CLAMP_FORCE.physical_to_raw(scenario.request_n(k * 1e-3)) for k in range(0, 150, 10)]
    got = [layout.unpack(f.data)["BrakeRequest_ClampForce"] for f in frames]
    assert got == expected and expected[10] == 10_000
    counters = [f.data[1] & 0x0F for f in frames]
    assert counters[:3] == [1, 2, 3]  # E2E counter, first frame carries 1


def test_ecu_runs_cycle_only_when_its_inputs_are_complete():
    corner = NODE_FACTORIES["plant"](OPTS)
    ecu = NODE_FACTORIES["ecu"](OPTS)
    vcu = NODE_FACTORIES["vcu"](OPTS)
    sensor_frames = corner.start()  # cycle 0: ClampForce + MotorState
    assert [f.arbitration_id for f in sensor_frames] == [ID_FORCE, ID_MOTOR]
    out = []
    for f in sensor_frames:
        out += ecu.on_frame(f)
    assert out == [] and ecu.cycle == 0  # cycle 0 also needs VCU_BrakeRequest
    assert [g for f in sensor_frames for g in vcu.on_frame(f)] == []  # request 0: at start
    out = ecu.on_frame(vcu.start()[0])
    assert [f.arbitration_id for f in out] == [ID_VOLTAGE, ID_STATUS] and ecu.cycle == 1
    nxt = corner.on_frame(out[0])
    assert [f.arbitration_id for f in nxt] == [ID_FORCE]  # cycle 1: ClampForce only
    out = ecu.on_frame(nxt[0])
    assert [f.arbitration_id for f in out] == [ID_VOLTAGE] and ecu.cycle == 2
    for _ in range(8):  # cycles 2..9
        out = ecu.on_frame(corner.on_frame(out[0])[0])
    sensor_frames = corner.on_frame(out[0])  # cycle 10: ClampForce + MotorState
    out = [g for f in sensor_frames for g in ecu.on_frame(f)]
    assert out == [] and ecu.cycle == 10  # still waits for the request of cycle 10
    request = [g for f in sensor_frames for g in vcu.on_frame(f)]  # MotorState -> request 10
    assert [f.arbitration_id for f in request] == [ID_REQUEST]
    out = ecu.on_frame(request[0])
    assert [f.arbitration_id for f in out] == [ID_VOLTAGE, ID_STATUS] and ecu.cycle == 11


def test_corner_stops_after_the_scenarios_cycles():
    corner = NODE_FACTORIES["plant"](dataclasses.replace(OPTS, duration_s_override=0.003))
    ecu = NODE_FACTORIES["ecu"](OPTS)
    cmd = ecu.task.step([])[0]  # a valid (0 V) command frame
    corner.start()
    sent = [corner.on_frame(cmd) for _ in range(5)]
    assert [len(s) > 0 for s in sent] == [True, True, False, False, False]
    assert corner.finished and corner.stats()["cycles_applied"] == 3


def _threads_on_virtual(roles, opts, mode="lockstep"):
    spec = BusSpec("virtual", channel=f"test_nodes_{mode}_{id(opts)}")
    stop = threading.Event()
    runners = {}
    for role in roles:
        node = NODE_FACTORIES[role](opts)
        runners[role] = NodeRunner(node, open_bus(spec, can_filters=id_filters(node.rx_ids)),
                                   stop=stop, max_wall_s=30.0)
    return spec, stop, runners


def test_lockstep_loop_on_virtual_bus_equals_closed_loop_with_full_ecu_frames():
    opts = NodeOptions("release", duration_s_override=0.4)
    spec, stop, runners = _threads_on_virtual(("plant", "ecu", "vcu"), opts)
    listener = open_bus(spec, can_filters=id_filters([ID_VOLTAGE]))
    threads = [threading.Thread(target=r.run, args=("lockstep",)) for r in runners.values()]
    for t in threads:
        t.start()
    voltage = []
    try:
        while len(voltage) < opts.cycles:
            msg = listener.recv(5.0)
            assert msg is not None, f"stalled after {len(voltage)} cycles"
            voltage.append(bytes(msg.data))
    finally:
        stop.set()
        for t in threads:
            t.join(5)
        for r in runners.values():
            close_bus(r.bus)
        close_bus(listener)
    adapter = FullEcuCycle()
    scenario = dataclasses.replace(get_scenario("release"), duration_s=0.4)
    run_closed_loop(scenario, adapter)
    assert voltage == adapter.voltage_frames
    assert runners["plant"].sent[ID_FORCE] == opts.cycles
    assert runners["ecu"].received[ID_REQUEST] == opts.cycles // 10


def test_echo_node_answers_pings_for_round_trip_measurement():
    spec, stop, runners = _threads_on_virtual(("echo",), OPTS)
    pinger = open_bus(spec)
    t = threading.Thread(target=runners["echo"].run, args=("lockstep",))
    t.start()
    try:
        rtts = measure_round_trips(pinger, 20)
    finally:
        stop.set()
        t.join(5)
        close_bus(pinger)
    assert len(rtts) == 20 and all(r > 0 for r in rtts)
    assert isinstance(runners["echo"].node, EchoNode) and runners["echo"].node.echoed == 20


def test_unknown_scenario_is_input_error():
    from firmware_model.errors import InputError

    with pytest.raises(InputError, match="scenario 'nope'"):
        NodeOptions("nope")


def test_ecu_stats_keep_the_last_cycle_with_a_valid_frame_per_channel():
    corner = NODE_FACTORIES["plant"](OPTS)
    ecu = NODE_FACTORIES["ecu"](OPTS)
    vcu = NODE_FACTORIES["vcu"](OPTS)
    for f in corner.start() + vcu.start():
        ecu.on_frame(f)  # cycle 0: all three valid
    ecu.tick([])  # cycles 1, 2: nothing arrives
    ecu.tick([])
    last = ecu.stats()["last_valid_cycle"]
    assert last == {"CORNER_ClampForce": 0, "CORNER_MotorState": 0, "VCU_BrakeRequest": 0}
    ecu.tick([corner.on_frame(CanFrame(ID_VOLTAGE, bytes(4)))[0]])  # cycle 3: a force frame
    assert ecu.stats()["last_valid_cycle"]["CORNER_ClampForce"] == 3


def test_the_nodes_agree_with_the_dbc_on_which_cycles_carry_the_10_ms_frames():
    """The VCU's clock (MotorState), the ECU's inputs and the corner's sending all
    count 10 ms frames in ECU cycles; a disagreement would put requests in wrong cycles."""
    from bench.nodes import null
    from hil.nodes import ecu, vcu
    from hil.nodes.factory import PERIOD_S
    from firmware_model.corner_com import CornerComConfig

    contract = load_contract()
    every = {name: round(contract.frame(name).cycle_time_ms * 1e-3 / PERIOD_S)
             for name in ("CORNER_MotorState", "VCU_BrakeRequest", "ECU_Status")}
    assert set(every.values()) == {10}
    assert vcu.REQUEST_EVERY == ecu.INPUT_EVERY == null.REQUEST_EVERY == 10
    assert CornerComConfig().motor_state_period_cycles == 10


def test_every_sender_of_the_dbc_is_a_built_in_node_role():
    """The DBC's sending nodes map one to one onto the product's node roles."""
    from hil.nodes.factory import BUILTIN_NODES, ROLE_OF_DBC_NODE

    senders = {layout.sender for layout in load_contract().frames}
    assert set(ROLE_OF_DBC_NODE) == senders
    assert sorted(ROLE_OF_DBC_NODE.values()) == sorted(BUILTIN_NODES)
