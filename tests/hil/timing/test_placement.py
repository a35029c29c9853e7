"""CPU placement of a run's processes (hil.timing.placement): the plan per mode and bus, the
pinning itself, and that a placed lockstep run carries the same frames as an unplaced one."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from firmware_model.errors import InputError
from hil.bus.selection import BusSpec
from hil.nodes.factory import NodeOptions
from hil.timing.placement import (
    LOCKSTEP_SPIN_S,
    MONITOR,
    RECORDER_NAP_S,
    available_cpus,
    busy_polling,
    lockstep_spin,
    parse_cpus,
    pinned,
    plan_for,
    recorder_nap,
)
from hil.run.loop import RunConfig, run_hil
from hil.run.summary import build_summary

REPO = Path(__file__).resolve().parents[3]


def test_pair_puts_corner_and_ecu_on_the_first_cpu_and_the_rest_elsewhere():
    plan = plan_for("pair", "lockstep", [3, 1, 2])
    assert plan == {"plant": {1}, "ecu": {1}, "vcu": {2, 3}, MONITOR: {2, 3}}


def test_split_gives_corner_and_ecu_a_cpu_each_and_they_busy_poll():
    two = plan_for("split", "lockstep", [1, 0])
    assert two == {"plant": {0}, "ecu": {1}, "vcu": {1}, MONITOR: {0}}
    assert plan_for("split", "lockstep", [0, 1, 2, 3]) == {
        "plant": {0}, "ecu": {1}, "vcu": {2, 3}, MONITOR: {2, 3}}
    assert busy_polling(two) and lockstep_spin(two) == {"plant": LOCKSTEP_SPIN_S,
                                                        "ecu": LOCKSTEP_SPIN_S}
    assert recorder_nap(two) == RECORDER_NAP_S > 0


def test_nodes_that_share_a_cpu_or_are_not_placed_never_busy_poll():
    for plan in (plan_for("pair", "lockstep", [0, 1]), {}, {"plant": {0}}):
        assert not busy_polling(plan) and lockstep_spin(plan) == {}


def test_real_time_priority_nodes_never_busy_poll():
    """A SCHED_FIFO node that busy-polls would starve the VCU and recorder beside it."""
    split = plan_for("split", "lockstep", [0, 1])
    assert lockstep_spin(split, rt_priority=50) == {} and lockstep_spin(split, 0) != {}


def test_the_recorder_naps_in_placed_runs_only():
    assert recorder_nap(plan_for("pair", "lockstep", [0, 1])) == RECORDER_NAP_S
    assert recorder_nap(plan_for("none", "lockstep", [0, 1])) == 0.0
    assert recorder_nap(plan_for("split", "realtime", [0, 1])) == 0.0


@pytest.mark.parametrize("policy", ["split", "pair"])
@pytest.mark.parametrize("mode, cpus, relayed", [
    ("realtime", [0, 1], False),  # paired, the two tasks waited for each other (measured)
    ("lockstep", [0], False),  # nothing to spread over
    ("lockstep", [0, 1], True),  # python-can-remote: every frame crosses the server
])
def test_placement_places_nothing_where_it_does_not_help(policy, mode, cpus, relayed):
    assert plan_for(policy, mode, cpus, relayed=relayed) == {}


def test_none_places_nothing_and_an_unknown_policy_is_an_input_error():
    assert plan_for("none", "lockstep", [0, 1]) == {}
    with pytest.raises(InputError, match="--placement 'spread': unknown"):
        plan_for("spread", "lockstep", [0, 1])


def test_parse_cpus_reads_lists_and_names_what_is_wrong():
    first = available_cpus()[0]
    assert parse_cpus(f"{first}") == {first}
    with pytest.raises(InputError, match="expected CPU numbers separated by commas"):
        parse_cpus("0-1")
    with pytest.raises(InputError, match="CPU 4096 not available"):
        parse_cpus("4096")
    with pytest.raises(InputError, match="expected at least one CPU number"):
        parse_cpus(" , ")


def test_pinned_runs_the_block_on_the_cpus_and_restores_them_even_on_error():
    before = os.sched_getaffinity(0)
    one = frozenset({min(before)})
    with pytest.raises(RuntimeError), pinned(one) as applied:
        assert os.sched_getaffinity(0) == one and applied == str(min(before))
        raise RuntimeError("inside")
    assert os.sched_getaffinity(0) == before


def test_node_with_a_cpu_it_may_not_use_exits_2_with_one_line(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "hil.cli", "node", "plant", "--channel", str(tmp_path / "m"),
         "--cpus", "4096"], cwd=REPO, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "--cpus '4096': CPU 4096 not available" in lines[0]


def _lockstep(placement: str):
    cfg = RunConfig(options=NodeOptions("step", duration_s_override=0.3), mode="lockstep",
                    bus=BusSpec(interface="emb-mesh"), progress=False, placement=placement)
    result = run_hil(cfg)
    assert result.error is None, result.error
    return result, build_summary(result, cfg, reference=False)


@pytest.mark.skipif(len(available_cpus()) < 2, reason="placement needs two CPUs: both "
                    "policies place nothing on one")
@pytest.mark.parametrize("policy", ["split", "pair"])
def test_a_placed_lockstep_run_pins_its_nodes_as_planned_and_carries_the_same_frames(policy):
    plan = plan_for(policy, "lockstep")
    assert plan
    before = os.sched_getaffinity(0)
    placed, placed_summary = _lockstep(policy)
    free, free_summary = _lockstep("none")
    want = {role: ",".join(str(c) for c in sorted(cpus)) for role, cpus in plan.items()}
    # the recorder's entry is what pinning it returned: the CPUs it ran on
    assert placed.placement == want and placed_summary["placement"] == want
    spin = lockstep_spin(plan)  # split: the corner and the ECU busy-poll, nobody else
    for role in ("plant", "ecu", "vcu"):
        assert placed.node_stats[role]["cpus"] == want.get(role, "any")
        assert free.node_stats[role]["cpus"] == "any"
        assert placed.node_stats[role]["lockstep_spin_s"] == spin.get(role, 0.0)
        assert free.node_stats[role]["lockstep_spin_s"] == 0.0
    assert free.placement == {}
    assert placed.recorder_nap_s == recorder_nap(plan) > 0 and free.recorder_nap_s == 0.0
    assert placed_summary["waiting"] == {
        "lockstep_spin_s": {role: spin.get(role, 0.0) for role in ("ecu", "plant", "vcu")},
        "recorder_nap_s": recorder_nap(plan)}
    assert placed.monitor.voltage_frames == free.monitor.voltage_frames
    assert placed_summary["voltage_frames_sha256"] == free_summary["voltage_frames_sha256"]
    assert os.sched_getaffinity(0) == before  # the recorder's pinning ended with its run


def test_a_run_whose_own_pinning_is_refused_says_so_and_still_runs(monkeypatch):
    """The recorder's entry is what pinning it gave, not what was planned."""
    planned = plan_for("pair", "lockstep")

    def refuse(_pid, _cpus):
        raise OSError(22, "Invalid argument")

    monkeypatch.setattr(os, "sched_setaffinity", refuse)  # this process only: the nodes pin
    result, _ = _lockstep("pair")
    if not planned:  # one CPU: nothing to place, nothing reported
        assert result.placement == {}
        return
    assert result.placement["monitor"].startswith("any (") and "refused" in result.placement["monitor"]
    assert result.node_stats["plant"]["cpus"] == result.placement["plant"]
