"""The node registry: the product's three nodes built in, benchmark nodes by entry point."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from importlib.metadata import entry_points
from pathlib import Path

from hil.nodes.factory import BUILTIN_NODES, NODE_ENTRY_POINTS, NODE_FACTORIES, NodeOptions


def test_the_product_builds_only_plant_ecu_and_vcu():
    assert sorted(BUILTIN_NODES) == ["ecu", "plant", "vcu"]
    for role, make in BUILTIN_NODES.items():
        assert make.__module__ == "hil.nodes.factory", role


def test_benchmark_nodes_arrive_by_entry_point_from_the_benchmark_tree():
    plugged = {ep.name: ep.value for ep in entry_points(group=NODE_ENTRY_POINTS)}
    assert {"echo", "null-plant", "null-ecu", "null-vcu"} <= set(plugged)
    assert all(value.startswith("bench.") for value in plugged.values())
    assert set(NODE_FACTORIES) == set(BUILTIN_NODES) | set(plugged)
    node = NODE_FACTORIES["null-ecu"](NodeOptions("step", duration_s_override=0.005))
    assert type(node).__module__ == "bench.nodes.null"


def _fake_distribution(site: Path, body: str) -> None:
    """A real installed distribution (dist-info with entry_points.txt) on a path."""
    dist = site / "fake_nodes-1.0.dist-info"
    dist.mkdir(parents=True)
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: fake-nodes\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text(textwrap.dedent(body))
    (site / "fake_nodes.py").write_text("def make(options):\n    return 'fake node'\n")


def _registry_in_child(site: Path) -> subprocess.CompletedProcess:
    code = ("import sys; sys.path.insert(0, sys.argv[1])\n"
            "from hil.nodes.factory import NODE_FACTORIES, NodeOptions\n"
            "print(sorted(NODE_FACTORIES)); print(NODE_FACTORIES['fake'](NodeOptions()))\n")
    return subprocess.run([sys.executable, "-c", code, str(site)], capture_output=True,
                          text=True, timeout=120)


def test_an_installed_plugin_adds_a_node(tmp_path):
    _fake_distribution(tmp_path, "[emb_hil.nodes]\nfake = fake_nodes:make\n")
    proc = _registry_in_child(tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "'fake'" in proc.stdout and "fake node" in proc.stdout


def test_a_plugin_cannot_replace_a_built_in_node(tmp_path):
    _fake_distribution(tmp_path, "[emb_hil.nodes]\necu = fake_nodes:make\n")
    proc = _registry_in_child(tmp_path)
    assert proc.returncode != 0
    assert "node 'ecu' is built in" in proc.stderr
