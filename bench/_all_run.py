"""`emb-hil bench all`: running the targets, each as a child process.

What lives here: each target's options in a full and a ``--quick`` run (``OPTIONS``) and
its time limit (``TIME_LIMIT_S``), :func:`target_argv`, :func:`run_target` (one child
``python -m hil.cli bench TARGET ... --json FILE`` under a Supervisor, its stderr copied
as it comes, stopped past its limit), :func:`machine_facts` and :func:`measure`, which
runs every target once and gathers their JSON outputs.
"""

from __future__ import annotations

import contextlib
import datetime as dt
import json
import os
import platform
import shlex
import sys
import tempfile
import time
from importlib import metadata
from pathlib import Path

from bench._all_figures import TARGETS
from hil.process.supervisor import Supervisor

#: each target's options in a full run and in a --quick one (--json is added)
OPTIONS: dict[str, dict[str, list[str]]] = {
    "full": {
        "controller": ["--rounds", "7", "--inputs", "5000"],
        "plant": ["--repeats", "5"],
        "hil": ["--scenario", "sine", "--duration", "5", "--realtime-duration", "60",
                "--pings", "2000", "--compare", "remote"],
    },
    "quick": {
        "controller": ["--rounds", "3", "--inputs", "2000"],
        "plant": ["--repeats", "2", "--no-hil-baseline"],
        "hil": ["--scenario", "sine", "--duration", "0.5", "--realtime-duration", "1",
                "--pings", "200", "--compare"],
    },
}
#: wall-time limit of each target (s), far above what it takes
TIME_LIMIT_S = {"controller": 120.0, "plant": 300.0, "hil": 600.0}
POLL_S = 0.2


def machine_facts() -> dict:
    """What the machine is, read now (no host name)."""
    model = ""
    with contextlib.suppress(OSError):
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    versions = {}
    for dist in ("numpy", "scipy", "numba", "python-can"):
        with contextlib.suppress(metadata.PackageNotFoundError):
            versions[dist] = metadata.version(dist)
    usable = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None
    return {"cpus": os.cpu_count(), "usable_cpus": usable, "cpu_model": model,
            "system": f"{platform.system()} {platform.release()}",
            "python": platform.python_version(), "versions": versions}


def target_argv(target: str, quick: bool, json_path: Path) -> list[str]:
    return ["bench", target, *OPTIONS["quick" if quick else "full"][target],
            "--json", str(json_path)]


def run_target(target: str, argv: list[str], sup: Supervisor, limit_s: float,
               echo=None) -> float:
    """Run ``python -m hil.cli *argv`` (its stdout shared, its stderr copied to
    ``echo`` as it comes); wall seconds it took. RuntimeError naming the target and its
    last error line if it fails or exceeds ``limit_s``."""
    echo = echo or sys.stderr
    start = time.monotonic()
    child = sup.start(target, "hil.cli", argv, stdout=None)
    log = child.log_path
    seen = 0

    def copy() -> None:
        nonlocal seen
        if log is None or not log.exists():
            return
        with open(log, "rb") as f:
            f.seek(seen)
            data = f.read()
        seen += len(data)
        if data:
            echo.write(data.decode(errors="replace"))
            echo.flush()

    while child.poll() is None:
        copy()
        if time.monotonic() - start > limit_s:
            sup.stop(child)
            raise RuntimeError(f"bench {target}: still running after {limit_s:.0f} s, stopped")
        time.sleep(POLL_S)
    copy()
    code = child.poll()
    if code != 0:
        tail = child.log_tail(1) or "(no error output)"
        raise RuntimeError(f"`emb-hil {shlex.join(argv)}` exited with {code}: {tail}")
    return time.monotonic() - start


def measure(quick: bool, note: str = "", log=print) -> dict:
    """Every target once; the figures of each, its argv and wall time, the machine."""
    results: dict = {"schema": 1, "quick": quick, "note": note,
                     "measured_at": dt.datetime.now(dt.UTC).strftime("%Y-%m-%d %H:%M UTC"),
                     "machine": machine_facts(), "targets": {}}
    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory(prefix="emb-hil-bench-all-") as tmp, \
            Supervisor(Path(tmp)) as sup:
        for i, target in enumerate(TARGETS, 1):
            out = Path(tmp) / f"{target}.json"
            argv = target_argv(target, quick, out)
            log(f"bench all [{i}/{len(TARGETS)}]: emb-hil {shlex.join(argv[:-2])}")
            wall = run_target(target, argv, sup, TIME_LIMIT_S[target])
            try:
                figures = json.loads(out.read_text())
            except (OSError, ValueError) as err:
                raise RuntimeError(f"bench {target}: no readable --json output ({err})") from None
            results["targets"][target] = {"argv": argv[:-2], "wall_s": wall, "figures": figures}
    results["machine"]["loadavg_1min"] = [load_before[0], os.getloadavg()[0]]
    return results
