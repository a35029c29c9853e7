"""Supervisor: real child processes, exit codes, no leftovers."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import psutil

from hil.process.supervisor import Supervisor


def test_child_that_dies_is_reported_with_its_exit_code(tmp_path):
    with Supervisor(tmp_path) as sup:
        child = sup.start("bad", "can_remote", ["--interface=no_such_interface"])
        child.popen.wait(timeout=30)
        exits = sup.unexpected_exits()
        assert [e.name for e in exits] == ["bad"]
        assert exits[0].returncode == 2
        assert "exit code 2" in exits[0].describe()
        assert "invalid choice" in child.log_tail()


def test_stop_all_terminates_and_reaps_every_child(tmp_path):
    sup = Supervisor(tmp_path)
    pids = [
        sup.start(f"srv{i}", "can_remote", ["--interface=virtual", "-H", "127.0.0.1", "-p", "0"]).pid
        for i in range(2)
    ]
    time.sleep(0.3)
    codes = sup.stop_all()
    assert set(codes) == {"srv0", "srv1"}
    assert all(not psutil.pid_exists(p) for p in pids)
    assert sup.unexpected_exits() == []  # stopping on request is not a failure


def test_children_die_with_a_sigkilled_parent(tmp_path):
    script = (
        "import sys,time; from pathlib import Path; from hil.process.supervisor import Supervisor\n"
        "s=Supervisor(Path(sys.argv[1]))\n"
        "c=s.start('srv','can_remote',['--interface=virtual','-H','127.0.0.1','-p','0'])\n"
        "print(c.pid, flush=True); time.sleep(60)\n"
    )
    parent = subprocess.Popen(
        [sys.executable, "-c", script, str(tmp_path)], stdout=subprocess.PIPE, text=True
    )
    child_pid = int(parent.stdout.readline())
    assert psutil.pid_exists(child_pid)
    os.kill(parent.pid, signal.SIGKILL)
    parent.wait(timeout=10)
    deadline = time.monotonic() + 10
    while psutil.pid_exists(child_pid) and time.monotonic() < deadline:
        try:
            if psutil.Process(child_pid).status() == psutil.STATUS_ZOMBIE:
                break
        except psutil.NoSuchProcess:
            break
        time.sleep(0.05)
    gone = not psutil.pid_exists(child_pid) or psutil.Process(child_pid).status() == psutil.STATUS_ZOMBIE
    assert gone
