"""A signal that arrives while a file is created or a child is forked is held back and
delivered right after, never lost and never leaving a file or a child behind."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap

import pytest

from hil.process.signals import deferred_signals
from hil.process.supervisor import Interrupted, raise_on_signals


def test_a_signal_within_the_block_is_raised_after_it_once():
    reached_end = False
    with raise_on_signals(), pytest.raises(Interrupted) as caught:
        with deferred_signals():
            os.kill(os.getpid(), signal.SIGTERM)
            os.kill(os.getpid(), signal.SIGTERM)
            for _ in range(1000):  # many chances for the interpreter to run a handler
                pass
            reached_end = True
    assert reached_end
    assert caught.value.signum == signal.SIGTERM


def test_the_previous_handlers_are_back_after_the_block():
    before = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    with deferred_signals():
        pass
    assert {s: signal.getsignal(s) for s in before} == before


def test_a_signal_in_the_fork_of_a_child_stops_the_command_with_the_child_stopped(tmp_path):
    # The signal arrives in an at-fork hook of the parent, where an exception is ignored:
    # without the deferral Supervisor.start returns as if nothing happened.
    script = textwrap.dedent("""
        import os, signal, sys
        from pathlib import Path
        from hil.process.supervisor import Interrupted, Supervisor, raise_on_signals
        os.register_at_fork(after_in_parent=lambda: os.kill(os.getpid(), signal.SIGTERM))
        with raise_on_signals(), Supervisor(Path(sys.argv[1])) as sup:
            try:
                sup.start("sleeper", "time")  # python -m time: exits at once with usage
            except Interrupted as err:
                print("interrupted", err.signum, len(sup.children))
            else:
                print("lost")
    """)
    out = subprocess.run([sys.executable, "-c", script, str(tmp_path)], capture_output=True,
                         text=True, timeout=60)
    assert out.stdout.split() == ["interrupted", str(int(signal.SIGTERM)), "1"], out
