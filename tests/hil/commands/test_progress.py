"""Progress on stderr: a bar on a terminal, plain lines (no carriage return) elsewhere.

Real processes: stderr a file (a CI log) or the slave side of a pseudo-terminal.
"""

from __future__ import annotations

import fcntl
import io
import os
import pty
import struct
import subprocess
import sys
import termios
from pathlib import Path

from hil.commands._progress import Progress

REPO = Path(__file__).resolve().parents[3]


def test_a_redirected_stderr_gets_lines_without_carriage_returns(tmp_path):
    log = tmp_path / "ci.log"
    with open(log, "w") as err:
        proc = subprocess.run([sys.executable, "-m", "hil.cli", "sim", "--scenario", "sine"],
                              cwd=tmp_path, stdout=subprocess.PIPE, stderr=err, text=True,
                              timeout=240)
    assert proc.returncode == 0
    text = log.read_text()
    assert "\r" not in text and "Traceback" not in text
    for line in text.splitlines():  # occasional whole lines, if any
        assert line.startswith("sim sine: ") and line.endswith(" %)"), line


def test_a_terminal_gets_a_bar(tmp_path):
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))  # a real size
    try:
        proc = subprocess.Popen([sys.executable, "-m", "hil.cli", "sim", "--scenario", "sine"],
                                cwd=tmp_path, stdout=subprocess.PIPE, stderr=slave,
                                stdin=subprocess.DEVNULL)
        os.close(slave)
        seen = b""
        while True:
            try:
                chunk = os.read(master, 4096)
            except OSError:  # the slave side closed
                break
            if not chunk:
                break
            seen += chunk
        assert proc.wait(timeout=240) == 0
    finally:
        os.close(master)
        if proc.poll() is None:
            proc.kill()
    assert b"\r" in seen and b"sim sine" in seen and b"cycles" in seen


def test_plain_lines_are_occasional():
    out = io.StringIO()
    with Progress("replay", total=1000, unit="frames", stream=out, every_s=3600) as bar:
        for done in range(1, 1001):
            bar.update(done)
    assert out.getvalue() == ""  # nothing within the first every_s
    with Progress("replay", total=1000, unit="frames", stream=out, every_s=0.0) as bar:
        bar.update(500, note="loop 1")
    assert out.getvalue() == "replay: 500/1000 frames (50 %) loop 1\n"


def test_disabled_progress_prints_nothing():
    out = io.StringIO()
    with Progress("x", total=3, stream=out, enabled=False, every_s=0.0) as bar:
        bar.update(1)
    assert out.getvalue() == ""


def test_no_command_writes_carriage_returns_itself():
    """Progress goes through hil/commands/_progress.py; no other module of the command
    line draws with carriage returns."""
    offenders = []
    for path in sorted((REPO / "hil").rglob("*.py")) + sorted((REPO / "bench").rglob("*.py")):
        if path.name == "_progress.py":
            continue
        for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            if "print(" in line and "\\r" in line:
                offenders.append(f"{path.relative_to(REPO)}:{n}")
    assert offenders == []
