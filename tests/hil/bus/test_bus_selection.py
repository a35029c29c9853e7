"""Bus selection: flags and python-can configuration give the bus nodes open."""

from __future__ import annotations

import argparse

import can
import pytest

from firmware_model.errors import InputError
from hil.bus.selection import BusSpec, add_bus_arguments, bus_kwargs, id_filters, open_bus, spec_from_args


def _args(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    add_bus_arguments(parser)
    return parser.parse_args(list(argv))


def test_default_is_a_managed_mesh_without_env():
    spec = spec_from_args(_args(), environ={})
    assert spec.interface == "emb-mesh" and spec.needs_managed_bus


def test_a_websocket_channel_without_bus_means_python_can_remote():
    spec = spec_from_args(_args("--channel", "ws://127.0.0.1:5000/"), environ={})
    assert spec.interface == "remote" and not spec.needs_managed_bus
    mesh = spec_from_args(_args("--channel", "/tmp/some-mesh"), environ={})
    assert mesh.interface == "emb-mesh" and mesh.channel == "/tmp/some-mesh"


def test_can_interface_env_switches_to_python_can_config():
    spec = spec_from_args(_args(), environ={"CAN_INTERFACE": "virtual"})
    assert spec.interface == "config"


def test_unknown_interface_is_input_error():
    with pytest.raises(InputError, match="--bus 'nosuchbus'"):
        spec_from_args(_args("--bus", "nosuchbus"), environ={})


def test_spec_round_trips_through_child_argv():
    spec = spec_from_args(
        _args("--bus", "socketcan", "--channel", "vcan0", "--bus-option", "bitrate=500000"),
        environ={},
    )
    again = spec_from_args(_args(*spec.to_argv()), environ={})
    assert again == spec and dict(again.options) == {"bitrate": 500000}


def test_config_resolution_reads_python_can_env_and_file(monkeypatch, tmp_path):
    monkeypatch.setenv("CAN_INTERFACE", "virtual")
    monkeypatch.setenv("CAN_CHANNEL", "from_env")
    kwargs = bus_kwargs(BusSpec(interface="config"), None)
    assert kwargs["interface"] == "virtual" and kwargs["channel"] == "from_env"
    monkeypatch.delenv("CAN_INTERFACE")
    monkeypatch.delenv("CAN_CHANNEL")
    conf = tmp_path / "can.conf"
    conf.write_text("[default]\ninterface = virtual\nchannel = from_file\n")
    kwargs = bus_kwargs(BusSpec(interface="config", config_file=str(conf)), None)
    assert kwargs["channel"] == "from_file"
    assert kwargs["receive_own_messages"] is False


def test_virtual_buses_exchange_frames_without_own_echo_and_with_filters():
    spec = BusSpec(interface="virtual", channel="test_bus_filters")
    a = open_bus(spec)
    b = open_bus(spec, can_filters=id_filters([0x0A0]))
    try:
        a.send(can.Message(arbitration_id=0x0B0, data=b"\x01", is_extended_id=False))
        a.send(can.Message(arbitration_id=0x0A0, data=b"\x02", is_extended_id=False))
        got = b.recv(1.0)
        assert got is not None and got.arbitration_id == 0x0A0
        assert b.recv(0.05) is None
        assert a.recv(0.05) is None  # no echo of own frames
    finally:
        a.shutdown()
        b.shutdown()


def test_shipped_profiles_resolve_to_their_interface():
    from pathlib import Path

    profiles = sorted((Path(__file__).resolve().parents[3] / "can" / "profiles").glob("*.conf"))
    assert len(profiles) >= 5
    for path in profiles:
        kwargs = bus_kwargs(BusSpec(interface="config", config_file=str(path)), None)
        assert kwargs["interface"] in can.VALID_INTERFACES, path.name
        assert kwargs["channel"] is not None, path.name


def test_every_managed_interface_has_a_manager_and_no_other():
    """hil.bus.selection names the interfaces a command owns (it cannot import hil.bus.managed,
    which imports it); the registry of managers must list exactly those."""
    from hil.bus.selection import MANAGED_INTERFACES
    from hil.bus.managed import MANAGED_BUSES

    assert sorted(MANAGED_BUSES) == sorted(MANAGED_INTERFACES)
