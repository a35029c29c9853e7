"""`emb-hil run` end to end: real processes, the default python-can-remote bus, logs."""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import can
import psutil
import pytest

from hil.sim.closed_loop import run_closed_loop
from hil.sim.loop_adapter import FullEcuCycle
from hil.run.summary import voltage_digest
from hil.scenarios import get_scenario

REPO = Path(__file__).resolve().parents[3]
DBC = REPO / "dbc" / "emb.dbc"
SCENARIO, DURATION_S = "step", 0.2
CYCLES = 200


def emb_hil(*args: str, timeout: float = 120.0) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "hil.cli", *args],
        capture_output=True, text=True, timeout=timeout, cwd=REPO,
    )


@pytest.fixture(scope="module")
def closed_loop_frames() -> list[bytes]:
    adapter = FullEcuCycle()
    scenario = dataclasses.replace(get_scenario(SCENARIO), duration_s=DURATION_S)
    run_closed_loop(scenario, adapter)
    return adapter.voltage_frames


@pytest.fixture(scope="module")
def lockstep_runs(tmp_path_factory):
    """Two lockstep runs of one scenario on the default bus; the first writes one log
    per format (.asc, .blf, .log) and a plot, the second an .asc log."""
    out = tmp_path_factory.mktemp("lockstep")
    runs = []
    for i, suffixes in enumerate(((".asc", ".blf", ".log"), (".asc",))):
        logs = [out / f"run{i}{suffix}" for suffix in suffixes]
        js = out / f"run{i}.json"
        args = ["run", "--scenario", SCENARIO, "--duration", str(DURATION_S), "--json", str(js)]
        for log in logs:
            args += ["--log", str(log)]
        if i == 0:
            args += ["--plot", str(out / "run0.png")]
        proc = emb_hil(*args)
        assert proc.returncode == 0, proc.stderr
        runs.append((logs, json.loads(js.read_text()), proc))
    assert (out / "run0.png").stat().st_size > 10_000
    return runs


def _voltage_payloads(log: Path) -> list[bytes]:
    return [bytes(m.data) for m in can.LogReader(str(log)) if m.arbitration_id == 0x0A0]


def test_lockstep_voltage_frames_are_byte_identical_across_runs_and_to_closed_loop(
    lockstep_runs, closed_loop_frames
):
    digests = {s["voltage_frames_sha256"] for _, s, _ in lockstep_runs}
    assert digests == {voltage_digest(closed_loop_frames)}
    for logs, summary, _ in lockstep_runs:
        assert summary["cycles_completed"] == CYCLES and summary["ok"]
        for log in logs:
            assert _voltage_payloads(log) == closed_loop_frames, log.name


def test_lockstep_voltages_equal_emb_hil_sim_with_the_fixed_point_controller(lockstep_runs):
    """The literal `emb-hil sim` loop (ForceErrorCycle + the default controller, no COM)."""
    from firmware_model.com_contract import ECU_VOLTAGE_CMD, load_contract
    from firmware_model.controllers import make_ecu_controller
    from hil.sim.closed_loop import ForceErrorCycle

    layout = load_contract().frame(ECU_VOLTAGE_CMD)
    scenario = dataclasses.replace(get_scenario(SCENARIO), duration_s=DURATION_S)
    sim = run_closed_loop(scenario, ForceErrorCycle(make_ecu_controller()))
    asc = lockstep_runs[0][0][0]
    bus = [layout.unpack(d)["VoltageCmd_MotorVoltage"] for d in _voltage_payloads(asc)]
    assert bus == [int(v) for v in sim.voltage_raw]
    assert max(abs(v) for v in bus) > 1000  # the step really drives the motor


def test_summary_counts_frames_states_and_metrics(lockstep_runs):
    summary = lockstep_runs[0][1]
    frames = summary["frames"]
    assert frames["0x0A0"]["on_bus"] == CYCLES and frames["0x0A0"]["sent"] == CYCLES
    assert frames["0x0A0"]["received"] == {"plant": CYCLES}  # the DBC's receiver only
    assert frames["0x0C0"]["received"] == {"ecu": CYCLES // 10, "vcu": CYCLES // 10}
    assert frames["0x0B0"]["received"] == {"ecu": CYCLES}
    assert frames["0x0B0"]["receiver_checks"]["ecu"]["valid_frames"] == CYCLES
    assert frames["0x180"]["received"] == {"vcu": CYCLES // 10}
    metrics = summary["metrics"]
    assert metrics["voltage_frames_equal_closed_loop"] is True
    assert metrics["bus"] == metrics["closed_loop"]
    assert metrics["within_tolerance"] is True and metrics["tolerance_violations"] == []
    assert metrics["bus"]["max_abs_voltage_v"] > 10
    assert frames["0x100"]["on_bus"] == CYCLES // 10 and frames["0x0C0"]["on_bus"] == CYCLES // 10
    assert all(f["lost_counter_gaps"] == 0 and f["e2e_crc_errors"] == 0 for f in frames.values())
    assert summary["ecu_state_history"][0]["state"] == "ACTIVE"
    assert summary["sim_s"] == pytest.approx(DURATION_S)
    assert summary["bus"].startswith("emb-mesh /")  # the default bus
    assert summary["phases_s"]["start_s"] > 0


def test_logs_are_readable_by_cantools_decode(lockstep_runs, tmp_path):
    asc, _blf, candump = lockstep_runs[0][0]
    converted = tmp_path / "from_asc.log"
    subprocess.run([sys.executable, "-m", "can.logconvert", str(asc), str(converted)],
                   check=True, capture_output=True, timeout=60)
    for path in (candump, converted):
        out = subprocess.run([sys.executable, "-m", "cantools", "decode", str(DBC)],
                             stdin=path.open(), capture_output=True, text=True, timeout=60,
                             check=True).stdout
        assert out.count("ECU_VoltageCmd(") == CYCLES
        assert out.count("VCU_BrakeRequest(") == CYCLES // 10
        assert "VoltageCmd_MotorVoltage:" in out


def test_bad_input_is_one_line_exit_2(tmp_path):
    proc = emb_hil("run", "--scenario", "nope")
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "scenario 'nope'" in proc.stderr
    proc = emb_hil("run", "--log", str(tmp_path / "x.txt"))
    assert proc.returncode == 2 and "unsupported suffix" in proc.stderr


def test_virtual_bus_runs_nodes_in_one_process_with_same_frames(tmp_path, closed_loop_frames):
    js = tmp_path / "v.json"
    proc = emb_hil("run", "--scenario", SCENARIO, "--duration", str(DURATION_S), "--bus", "virtual",
                   "--json", str(js))
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(js.read_text())
    assert summary["voltage_frames_sha256"] == voltage_digest(closed_loop_frames)
    assert summary["bus"].startswith("virtual")
    # threads share the GIL: nobody busy-polls, the recorder blocks (nothing is placed)
    assert summary["waiting"] == {"lockstep_spin_s": {"ecu": 0.0, "plant": 0.0, "vcu": 0.0},
                                  "recorder_nap_s": 0.0}


def _descendants(pid: int) -> list[psutil.Process]:
    try:
        return psutil.Process(pid).children(recursive=True)
    except psutil.NoSuchProcess:
        return []


def _wait_for_node(run: subprocess.Popen, role: str, timeout_s: float = 60.0) -> psutil.Process:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        for p in _descendants(run.pid):
            try:
                if f"hil.nodes.main {role}" in " ".join(p.cmdline()):
                    return p
            except psutil.NoSuchProcess:
                continue
        time.sleep(0.05)
    raise AssertionError(f"node {role} did not start")


def _all_gone(procs: list[psutil.Process], timeout_s: float = 10.0) -> bool:
    _, alive = psutil.wait_procs(procs, timeout=timeout_s)
    return not alive


def _start_long_run(tmp_path: Path, log: Path, *extra: str,
                    tmpdir: Path | None = None) -> subprocess.Popen:
    """``tmpdir``: the run's TMPDIR (where it makes its bus directory), so a test can
    see exactly what its own run left, whatever other runs do meanwhile."""
    env = None if tmpdir is None else {**os.environ, "TMPDIR": str(tmpdir)}
    return subprocess.Popen(
        [sys.executable, "-m", "hil.cli", "run", "--scenario", SCENARIO, "--duration", "60",
         "--log", str(log), "--quiet", *extra],
        cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
    )


def _wait_log_frames(log: Path, count: int = 30, timeout_s: float = 60.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if log.exists() and log.read_text(errors="replace").count(" Rx ") >= count:
            return
        time.sleep(0.1)
    raise AssertionError("the run did not start logging")


def test_a_node_that_dies_is_reported_and_nothing_is_left_behind(tmp_path):
    run = _start_long_run(tmp_path, tmp_path / "x.asc")
    ecu = _wait_for_node(run, "ecu")
    _wait_log_frames(tmp_path / "x.asc")
    family = _descendants(run.pid)
    os.kill(ecu.pid, signal.SIGKILL)
    _, err = run.communicate(timeout=60)
    assert run.returncode == 1
    assert f"node ecu (pid {ecu.pid}) exited with killed by SIGKILL" in err
    assert _all_gone(family)


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
@pytest.mark.parametrize("bus, children", [("emb-mesh", 3), ("remote", 4)])  # + bus server
def test_signal_stops_every_child_and_closes_the_log(tmp_path, signum, bus, children):
    log = tmp_path / "sig.asc"
    # a TMPDIR of its own, short enough for unix socket paths (pytest's tmp_path is not)
    own_tmp = Path(tempfile.mkdtemp(prefix="emb-sig-"))
    run = _start_long_run(tmp_path, log, "--bus", bus, tmpdir=own_tmp)
    _wait_log_frames(log)
    family = _descendants(run.pid)
    assert len(family) == children
    run.send_signal(signum)
    run.communicate(timeout=60)
    assert run.returncode == 128 + signum
    assert _all_gone(family)
    assert list(own_tmp.iterdir()) == []  # the run's bus directory is gone too
    own_tmp.rmdir()  # empty: checked above
    text = log.read_text()
    assert text.rstrip().endswith("End TriggerBlock")  # closed, not just flushed
    assert len(list(can.LogReader(str(log)))) > 30


def test_sigkill_of_the_run_leaves_no_child_and_a_readable_asc(tmp_path):
    log = tmp_path / "killed.asc"
    run = _start_long_run(tmp_path, log)
    _wait_log_frames(log)
    family = _descendants(run.pid)
    run.kill()
    run.communicate(timeout=30)
    assert _all_gone(family)  # PR_SET_PDEATHSIG takes the children along
    frames = list(can.LogReader(str(log)))
    lines = [ln for ln in log.read_text().splitlines() if " Rx " in ln]
    assert len(frames) == len(lines) > 30
    assert frames[-1].arbitration_id in (0x0A0, 0x0B0, 0x0C0, 0x100, 0x180)
    # its work directory stayed behind (no cleanup ran); the next run's sweep takes it
    from hil.process.leftovers import STALE_AFTER_S, sweep
    from hil.run.loop import RUN_PID_FILE, RUN_PREFIX, _run_alive

    left = [d for d in Path(tempfile.gettempdir()).glob(RUN_PREFIX + "*")
            if (d / RUN_PID_FILE).is_file() and (d / RUN_PID_FILE).read_text() == str(run.pid)]
    assert len(left) == 1
    assert left[0] not in sweep(RUN_PREFIX, _run_alive)  # too young yet
    assert left[0] in sweep(RUN_PREFIX, _run_alive, now_s=time.time() + STALE_AFTER_S + 60)
    assert not left[0].exists()


def test_realtime_run_reports_timing_and_accounts_for_every_frame(tmp_path):
    js = tmp_path / "rt.json"
    proc = emb_hil("run", "--scenario", SCENARIO, "--duration", "0.3", "--mode", "realtime",
                   "--json", str(js))
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(js.read_text())
    assert summary["cycles_completed"] == 300
    ecu = summary["timing"]["ecu"]
    assert ecu["cycles"] == 300 and ecu["period_ms"] == 1.0
    assert 0 <= ecu["jitter_p50_ms"] <= ecu["jitter_p99_ms"] <= ecu["jitter_max_ms"]
    assert {"overruns", "missed_releases", "latency_p99_ms"} <= set(ecu)
    # every counted overrun (up to the logged 50) is diagnosed, by exactly one cause
    from hil.timing.clock import CAUSES, OVERRUN_LOG

    assert set(ecu["overrun_causes"]) == set(CAUSES)
    assert sum(ecu["overrun_causes"].values()) == len(ecu["overruns_diagnosed"]) == min(
        ecu["overruns"], OVERRUN_LOG)
    # and every cycle's work CPU is kept: the ECU's tick takes CPU, never more than the max
    assert 0 < ecu["work_cpu_p50_ms"] <= ecu["work_cpu_p99_ms"] <= ecu["work_cpu_max_ms"]
    assert ecu["work_cpu_cycles"] == ecu["cycles"] and ecu["work_cpu_over_ms"] == 0.25
    assert summary["timing"]["plant"]["cycles"] == 301  # 300 sends + the last voltage applied
    for key, f in summary["frames"].items():
        # the bus loses nothing: the monitor and every receiver saw all sent frames
        assert f["on_bus"] == f["sent"], key
        assert all(n == 0 for n in f["lost"].values()), key
    assert summary["metrics"]["closed_loop"] is not None
    assert {"voltage_frames_equal_closed_loop", "within_tolerance"} <= set(summary["metrics"])


@pytest.mark.parametrize("interface", ["emb-mesh", "remote"])
def test_node_alone_joins_an_existing_bus(tmp_path, interface):
    """`emb-hil node plant --channel C` on a bus started elsewhere (an emb-mesh
    directory, a python-can-remote server); ECU and VCU in the test."""
    import threading

    from hil.bus.selection import BusSpec, close_bus, id_filters, open_bus
    from hil.bus.managed import start_managed_bus
    from hil.nodes.base import NodeRunner
    from hil.nodes.factory import NODE_FACTORIES, NodeOptions
    from hil.process.supervisor import Supervisor

    opts = NodeOptions(SCENARIO, duration_s_override=0.05)
    with Supervisor(tmp_path) as sup:
        server = start_managed_bus(BusSpec(interface), sup)
        spec = server.spec()
        stop = threading.Event()
        runners = []
        for role in ("ecu", "vcu"):
            node = NODE_FACTORIES[role](opts)
            runners.append(NodeRunner(node, open_bus(spec, can_filters=id_filters(node.rx_ids)),
                                      stop=stop, max_wall_s=60))
        threads = [threading.Thread(target=r.run, args=("lockstep",)) for r in runners]
        ecu_runner = runners[0]
        threads[0].start()  # the ECU listens before the corner starts
        stats = tmp_path / "plant.json"
        plant = subprocess.Popen(
            [sys.executable, "-m", "hil.cli", "node", "plant", "--channel", spec.channel,
             "--scenario", SCENARIO, "--duration", "0.05", "--stats", str(stats)],
            cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        # the VCU's request of cycle 0 must reach the ECU: start it right away too
        threads[1].start()
        try:
            plant.communicate(timeout=60)
        finally:
            stop.set()
            for t in threads:
                t.join(5)
            for r in runners:
                close_bus(r.bus)
            server.stop()
    assert plant.returncode == 0
    plant_stats = json.loads(stats.read_text())
    assert plant_stats["cycles_applied"] == 50
    assert plant_stats["sent"]["0x0B0"] == 50
    assert ecu_runner.node.cycle == 50


def test_tolerance_check_flags_metrics_outside_the_documented_bounds():
    from hil.run.summary import tolerance_check

    ref = {"iae_n_s": 1000.0, "rmse_n": 4000.0, "overshoot_pct": 2.0, "rise_time_s": 0.03,
           "steady_state_error_n": 10.0, "max_abs_voltage_v": 20.0}
    assert tolerance_check(dict(ref), ref, 10_000.0) == []
    worse = {**ref, "iae_n_s": 1060.0, "rise_time_s": None}
    bad = tolerance_check(worse, ref, 10_000.0)
    assert len(bad) == 2 and bad[0].startswith("iae_n_s") and bad[1].startswith("rise_time_s")
    assert tolerance_check({**ref, "steady_state_error_n": 109.0}, ref, 10_000.0) == []
    assert tolerance_check({**ref, "steady_state_error_n": 111.0}, ref, 10_000.0) != []
