"""SIGINT and SIGTERM at any moment of a run's or a node's life: exit code 130 / 143, no
traceback, no process left behind, a CAN log that reads to its last frame.

The signal goes to a real `emb-hil` process once it handles SIGTERM itself (``SigCgt``
in /proc/PID/status: :func:`hil.cli.main` installs its handlers before it imports
anything of the project), then after a delay that walks through the start-up (imports,
the bus, the nodes warming up) into the run.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest

from hil.logs.reader import read_log

DELAYS_S = (0.0, 0.2, 0.5, 1.0, 1.5, 3.0)


def handles_sigterm(pid: int) -> bool:
    """The process has a handler of its own for SIGTERM (bit 14 of SigCgt)."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return False
    mask = next(line.split()[1] for line in status.splitlines() if line.startswith("SigCgt:"))
    return bool(int(mask, 16) & (1 << (signal.SIGTERM - 1)))


def signal_when_ready(argv: list[str], cwd: Path, signum: int, delay_s: float
                      ) -> tuple[subprocess.CompletedProcess[str], list[psutil.Process]]:
    """Start `python -m hil.cli ARGV`; ``delay_s`` after it handles SIGTERM send
    ``signum``; its result and the children it had just before."""
    proc = subprocess.Popen([sys.executable, "-m", "hil.cli", *argv], cwd=cwd, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            stdin=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 60
        while not handles_sigterm(proc.pid):
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "no SIGTERM handler after 60 s"
            time.sleep(0.002)
        time.sleep(delay_s)
        try:
            children = psutil.Process(proc.pid).children(recursive=True)
        except psutil.NoSuchProcess:
            children = []
        assert proc.poll() is None, "the command ended before the signal"
        os.kill(proc.pid, signum)
        out, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err), children


def assert_gone(children: list[psutil.Process]) -> None:
    for child in children:
        try:
            assert child.status() == psutil.STATUS_ZOMBIE, f"left behind: {child.cmdline()}"
        except psutil.NoSuchProcess:
            pass


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["INT", "TERM"])
@pytest.mark.parametrize("delay_s", DELAYS_S)
def test_a_signal_at_any_moment_of_a_run_exits_128_plus_it(tmp_path, signum, delay_s):
    # lockstep, 30 simulated seconds: still running at the latest signal
    proc, children = signal_when_ready(
        ["run", "--scenario", "sine", "--duration", "30", "--quiet", "--log", "r.asc"],
        tmp_path, signum, delay_s)
    assert proc.returncode == 128 + signum, proc.stderr
    assert "Traceback" not in proc.stderr, proc.stderr
    assert "interrupted" in proc.stderr
    assert_gone(children)
    if (tmp_path / "r.asc").exists() and (tmp_path / "r.asc").stat().st_size > 200:
        read_log(tmp_path / "r.asc")  # strict: a cut-off last line would be an error
    assert sorted(p.name for p in tmp_path.iterdir()) in ([], ["r.asc"])


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["INT", "TERM"])
@pytest.mark.parametrize("delay_s", (0.0, 0.3, 1.0))
def test_a_signal_stops_a_node_with_128_plus_it(tmp_path, signum, delay_s):
    proc, children = signal_when_ready(
        ["node", "ecu", "--channel", str(tmp_path / "mesh"), "--max-wall", "60",
         "--stats", "ecu.json"], tmp_path, signum, delay_s)
    assert proc.returncode == 128 + signum, proc.stderr
    assert "Traceback" not in proc.stderr, proc.stderr
    assert_gone(children)
