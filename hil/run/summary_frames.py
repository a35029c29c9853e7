"""Frame accounting of an `emb-hil run` summary: per identifier, who sent and who received.

The senders come from the bus contract (the DBC's sending node of each frame, mapped to
the harness's roles by :data:`hil.nodes.factory.ROLE_OF_DBC_NODE`), the receivers from the nodes'
``rx_ids``. :func:`frame_summary` joins what the bus carried
(:meth:`hil.nodes.monitor.BusMonitor.frame_summary`) with the nodes' own counts: frames
sent, received per receiver, lost (sent minus received) and the receiving COM layer's
checks.
"""

from __future__ import annotations

from typing import Any

from firmware_model.com_contract import load_contract
from hil.nodes.corner import CornerNode
from hil.nodes.ecu import EcuNode
from hil.nodes.factory import ROLE_OF_DBC_NODE
from hil.nodes.monitor import BusMonitor
from hil.nodes.vcu import VcuNode

#: frame identifier -> the role that sends it (the bus contract's sender)
SENDERS = {layout.frame_id: ROLE_OF_DBC_NODE[layout.sender] for layout in load_contract().frames}
_RX_IDS = {"plant": CornerNode.rx_ids, "ecu": EcuNode.rx_ids, "vcu": VcuNode.rx_ids}
#: the nodes that receive each frame: those whose ``rx_ids`` name it (the VCU takes
#: CORNER_MotorState as the clock of a lockstep run, hil.nodes.vcu)
RECEIVERS = {fid: tuple(role for role, ids in _RX_IDS.items() if fid in ids) for fid in SENDERS}


def frame_summary(monitor: BusMonitor, node_stats: dict[str, dict]) -> dict[str, Any]:
    """The ``frames`` section of the summary (see :mod:`hil.run.summary`)."""
    out: dict[str, Any] = {}
    for key, bus in monitor.frame_summary().items():
        if key == "unknown":
            out[key] = bus
            continue
        fid = int(key, 16)
        sender = SENDERS.get(fid)
        sent = node_stats.get(sender, {}).get("sent", {}).get(key) if sender else None
        received = {
            r: node_stats.get(r, {}).get("received", {}).get(key, 0)
            for r in RECEIVERS.get(fid, ())
            if r in node_stats
        }
        entry = dict(bus)
        entry["on_bus"] = entry.pop("frames")
        entry["sent"] = sent
        entry["received"] = received
        if sent is not None:
            entry["lost"] = {r: sent - n for r, n in received.items()}
        checks = {
            r: node_stats[r]["rx_checks"][entry["name"]]
            for r in RECEIVERS.get(fid, ())
            if entry["name"] in node_stats.get(r, {}).get("rx_checks", {})
        }
        if checks:
            # the receiving COM layer's own verdict (E2E, range, length, timeouts)
            entry["receiver_checks"] = checks
        out[key] = entry
    return out
