"""The default bus: a python-can-remote server started and stopped by the harness."""

from __future__ import annotations

import can
import psutil
import pytest

from firmware_model.errors import InputError
from hil.bus.selection import bus_gone_errors, close_bus, id_filters, open_bus
from hil.bus.server import RemoteBusServer, port_accepts
from hil.process.supervisor import Supervisor


def test_server_connects_clients_with_filters_and_no_echo(tmp_path):
    with Supervisor(tmp_path) as sup, RemoteBusServer(sup) as server:
        assert server.url.startswith("ws://127.0.0.1:")
        a = open_bus(server.spec())
        b = open_bus(server.spec(), can_filters=id_filters([0x0A0]))
        try:
            a.send(can.Message(arbitration_id=0x0B0, data=b"\x01", is_extended_id=False))
            a.send(can.Message(arbitration_id=0x0A0, data=b"\x02\x03", is_extended_id=False))
            got = b.recv(2.0)
            assert got is not None and got.arbitration_id == 0x0A0 and bytes(got.data) == b"\x02\x03"
            assert not got.is_extended_id
            assert b.recv(0.1) is None
            assert a.recv(0.1) is None
        finally:
            close_bus(a)
            close_bus(b)


def test_server_is_gone_after_stop_and_clients_see_it(tmp_path):
    with Supervisor(tmp_path) as sup:
        server = RemoteBusServer(sup)
        server.start()
        pid, port = server.child.pid, server.port
        bus = open_bus(server.spec())
        server.stop()
        assert not psutil.pid_exists(pid) or psutil.Process(pid).status() == psutil.STATUS_ZOMBIE
        assert not port_accepts("127.0.0.1", port)
        with pytest.raises(bus_gone_errors()):
            for _ in range(50):
                bus.send(can.Message(arbitration_id=1, data=b"", is_extended_id=False))
                bus.recv(0.02)
        close_bus(bus)


def test_non_loopback_host_is_refused(tmp_path):
    with Supervisor(tmp_path) as sup, pytest.raises(InputError, match="loopback"):
        RemoteBusServer(sup, host="0.0.0.0")
