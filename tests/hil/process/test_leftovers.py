"""Sweeping the temporary directories of commands killed with kill -9 (hil.process.leftovers)."""

from __future__ import annotations

import os
import subprocess
import sys
import time

from hil.process.leftovers import STALE_AFTER_S, pid_alive, sweep
from hil.run.loop import RUN_PID_FILE, RUN_PREFIX, _run_alive


def _dead_pid() -> int:
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait(30)
    return child.pid


def test_pid_alive_tells_a_live_process_from_a_finished_one():
    assert pid_alive(os.getpid())
    assert not pid_alive(_dead_pid())


def test_only_old_directories_of_dead_runs_are_removed(tmp_path):
    dirs = {name: tmp_path / f"{RUN_PREFIX}{name}" for name in ("dead", "live", "young", "unknown")}
    for d in dirs.values():
        d.mkdir()
    (dirs["dead"] / RUN_PID_FILE).write_text(str(_dead_pid()))
    (dirs["young"] / RUN_PID_FILE).write_text(str(_dead_pid()))
    (dirs["live"] / RUN_PID_FILE).write_text(str(os.getpid()))
    (tmp_path / "emb-hil-other-x").mkdir()  # another prefix: never looked at
    old = time.time() - STALE_AFTER_S - 60
    for name in ("dead", "live", "unknown"):
        os.utime(dirs[name], (old, old))
    assert sweep(RUN_PREFIX, _run_alive, str(tmp_path)) == [dirs["dead"]]
    assert not dirs["dead"].exists()
    assert all(dirs[n].exists() for n in ("live", "young", "unknown"))
    assert (tmp_path / "emb-hil-other-x").exists()
