"""A full disk or an I/O error on an output: one line naming the file, exit code 1, every
other output still written, a CAN log that failed readable to its last frame.

The failures are real: ``/dev/full`` (every write fails with ENOSPC; a link named
``x.asc`` to it gives a log its format), a file size limit (``RLIMIT_FSIZE``: writes past
it fail with EFBIG, SIGXFSZ ignored) and, as root where loop devices mount, a small
ext2 file system that fills up (ENOSPC on a regular file).
"""

from __future__ import annotations

import json
import os
import resource
import shutil
import signal
import subprocess
import sys
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from hil.logs.reader import read_log
from hil.replay.reference_logs import reference_logs

FIG7 = next(path for entry, path in reference_logs() if entry["file"] == "paper-fig7.asc")
PNG = b"\x89PNG\r\n\x1a\n"


def emb_hil(*args: object, cwd: Path, preexec_fn: Callable[[], None] | None = None,
            timeout: float = 300.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "hil.cli", *map(str, args)], cwd=cwd,
                          capture_output=True, text=True, timeout=timeout,
                          stdin=subprocess.DEVNULL, preexec_fn=preexec_fn)


def size_limit(max_bytes: int) -> Callable[[], None]:
    """A preexec_fn: files of the process (and its children) end at ``max_bytes``."""

    def limit() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # EFBIG instead of a kill
        resource.setrlimit(resource.RLIMIT_FSIZE, (max_bytes, max_bytes))

    return limit


def error_lines(proc: subprocess.CompletedProcess[str]) -> list[str]:
    assert "Traceback" not in proc.stderr, proc.stderr
    return [line for line in proc.stderr.splitlines() if line.startswith("emb-hil: error:")]


@pytest.fixture()
def full(tmp_path: Path) -> Callable[[str], str]:
    """``full("x.asc")``: a link tmp_path/x.asc to /dev/full (writes fail: ENOSPC); its
    name, for commands run in tmp_path."""
    if not os.access("/dev/full", os.W_OK):
        pytest.skip("no writable /dev/full on this machine")

    def make(name: str) -> str:
        (tmp_path / name).symlink_to("/dev/full")
        return name

    return make


def test_run_with_the_summary_on_a_full_disk_keeps_the_log_and_the_plot(tmp_path, full):
    proc = emb_hil("run", "--scenario", "step", "--duration", "0.2", "--quiet",
                   "--json", "/dev/full", "--log", "ok.asc", "--log", full("full.blf"),
                   "--plot", "ok.png", cwd=tmp_path)
    assert proc.returncode == 1, proc.stderr
    errors = error_lines(proc)
    assert len(errors) == 2, proc.stderr
    assert errors[0].startswith("emb-hil: error: --log full.blf: cannot write (No space left")
    assert errors[1] == "emb-hil: error: --json /dev/full: cannot write (No space left on device)"
    frames = read_log(tmp_path / "ok.asc").frames
    assert sum(f.arbitration_id == 0x0A0 for f in frames) == 200  # every voltage frame
    assert (tmp_path / "ok.png").read_bytes()[:8] == PNG
    assert "cycles 200/200" in proc.stdout  # the summary is still printed
    assert sorted(p.name for p in tmp_path.iterdir()) == ["full.blf", "ok.asc", "ok.png"]


def test_run_whose_logs_hit_a_size_limit_cuts_them_at_their_last_frame(tmp_path):
    """RLIMIT_FSIZE 40 kB: the text logs (about 70 kB) fail in mid-run, the BLF (10 kB)
    and the summary (7 kB) are written whole."""
    proc = emb_hil("run", "--scenario", "paper-fig7", "--quiet", "--log", "r.asc", "--log",
                   "r.log", "--log", "r.blf", "--json", "r.json", cwd=tmp_path,
                   preexec_fn=size_limit(40_000))
    assert proc.returncode == 1, proc.stderr
    errors = error_lines(proc)
    assert [e.split(":")[2].strip() for e in errors] == ["--log r.asc", "--log r.log"], errors
    summary = json.loads((tmp_path / "r.json").read_text())
    assert summary["ok"] and summary["cycles_completed"] == 600
    total = sum(summary["frames"][k]["on_bus"] for k in summary["frames"] if k != "unknown")
    assert len(read_log(tmp_path / "r.blf").frames) == total
    for name, error in zip(("r.asc", "r.log"), errors):
        assert "File too large" in error and "frames kept" in error
        kept = int(error.split("; ")[1].split()[0])
        frames = read_log(tmp_path / name).frames  # strict: a cut-off line is an error
        assert 0 < len(frames) == kept < total
        assert (tmp_path / name).stat().st_size <= 40_000


@pytest.fixture()
def small_fs(tmp_path: Path) -> Iterator[Path]:
    """A directory on a 384 kB ext2 file system with about 30 kB free (a loop device)."""
    if os.geteuid() != 0 or not shutil.which("mke2fs") or not shutil.which("mount"):
        pytest.skip("needs root, mke2fs and mount for a loop device")
    image, mnt = tmp_path / "fs.img", tmp_path / "mnt"
    mnt.mkdir()
    with open(image, "wb") as f:
        f.truncate(384 * 1024)
    made = subprocess.run(["mke2fs", "-q", "-F", "-m", "0", "-N", "32", str(image)],
                          capture_output=True, text=True)
    if made.returncode != 0:
        pytest.skip(f"mke2fs: {made.stderr.strip()}")
    mounted = subprocess.run(["mount", "-o", "loop", str(image), str(mnt)],
                             capture_output=True, text=True)
    if mounted.returncode != 0:
        pytest.skip(f"cannot mount a loop device here: {mounted.stderr.strip()}")
    try:
        free = shutil.disk_usage(mnt).free
        (mnt / "filler").write_bytes(b"\0" * max(0, free - 30 * 1024))
        yield mnt
    finally:
        if subprocess.run(["umount", str(mnt)], capture_output=True).returncode != 0:
            subprocess.run(["umount", "-l", str(mnt)], capture_output=True)


def test_run_with_its_log_on_a_full_file_system_writes_the_summary_elsewhere(tmp_path, small_fs):
    proc = emb_hil("run", "--scenario", "paper-fig7", "--quiet", "--log", small_fs / "r.asc",
                   "--json", "s.json", cwd=tmp_path)
    assert proc.returncode == 1, proc.stderr
    (error,) = error_lines(proc)
    assert f"--log {small_fs / 'r.asc'}: cannot write (No space left on device)" in error
    kept = int(error.split("; ")[1].split()[0])
    assert 0 < len(read_log(small_fs / "r.asc").frames) == kept
    assert json.loads((tmp_path / "s.json").read_text())["cycles_completed"] == 600


@pytest.mark.parametrize("argv", [
    ["sim", "--scenario", "step", "--json", "/dev/full", "--plot", "ok.png"],
    ["openloop", "--json", "/dev/full", "--plot", "ok.png"],
    ["replay", FIG7, "--into", "ecu", "--json", "/dev/full", "--plot", "ok.png"],
    ["faults", "loop", "--fault", "drop@CORNER_ClampForce:start=400", "--cycles", "450",
     "--json", "/dev/full", "--plot", "ok.png"],
])
def test_a_json_on_a_full_disk_is_one_line_and_the_plot_is_still_written(tmp_path, full, argv):
    proc = emb_hil(*argv, cwd=tmp_path)
    assert proc.returncode == 1, proc.stderr
    assert error_lines(proc) == [
        "emb-hil: error: --json /dev/full: cannot write (No space left on device)"]
    assert (tmp_path / "ok.png").read_bytes()[:8] == PNG
    assert [p.name for p in tmp_path.iterdir()] == ["ok.png"]  # no temporary file left


def test_a_plot_on_a_full_disk_is_one_line_and_the_json_is_still_written(tmp_path, full):
    proc = emb_hil("sim", "--scenario", "step", "--json", "ok.json", "--plot", full("full.png"),
                   cwd=tmp_path)
    assert proc.returncode == 1, proc.stderr
    (error,) = error_lines(proc)
    assert error.startswith("emb-hil: error: --plot full.png: cannot write (No space left")
    assert json.loads((tmp_path / "ok.json").read_text())["scenario"] == "step"


def test_node_stats_on_a_full_disk_is_one_line_exit_1(tmp_path):
    proc = emb_hil("node", "vcu", "--channel", tmp_path / "mesh", "--max-wall", "0.5",
                   "--stats", "/dev/full", cwd=tmp_path)
    assert proc.returncode == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    assert "emb-hil node vcu: error: --stats /dev/full: cannot write (No space left on device)" \
        in proc.stderr


def test_a_bench_target_on_a_full_disk_is_one_line_exit_1(tmp_path):
    proc = emb_hil("bench", "controller", "--rounds", "1", "--inputs", "100", "--json",
                   "/dev/full", cwd=tmp_path)
    assert proc.returncode == 1, proc.stderr
    assert error_lines(proc) == [
        "emb-hil: error: --json /dev/full: cannot write (No space left on device)"]


def test_fuzzy_build_that_cannot_write_leaves_the_previous_table(tmp_path):
    out = tmp_path / "t.json"
    assert emb_hil("fuzzy", "build", "--out", out, cwd=tmp_path).returncode == 0
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    assert set(before) == {"t.json", "t.h"}
    proc = emb_hil("fuzzy", "build", "--out", out, cwd=tmp_path, preexec_fn=size_limit(4096))
    assert proc.returncode == 1, proc.stderr
    (error,) = error_lines(proc)
    assert error.startswith(f"emb-hil: error: --out {out}: cannot write (File too large")
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before


def test_an_output_that_fails_leaves_the_previous_file_and_no_temporary(tmp_path):
    old = tmp_path / "s.json"
    old.write_text('{"previous": true}\n')
    script = ("import sys; from hil.outputs import write_text\n"
              "try:\n    write_text(sys.argv[1], 'x' * 10000)\n"
              "except OSError as err:\n    print(err.strerror)\n")
    proc = subprocess.run([sys.executable, "-c", script, str(old)], capture_output=True,
                          text=True, timeout=60, preexec_fn=size_limit(1000))
    assert proc.stdout.strip() == "File too large", proc.stderr
    assert old.read_text() == '{"previous": true}\n'
    assert [p.name for p in tmp_path.iterdir()] == ["s.json"]
