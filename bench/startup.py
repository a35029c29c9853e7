"""`emb-hil bench startup`: wall seconds from exec to exit of `emb-hil --help` and of a
warm `emb-hil run`, against `python -c pass` measured in the same run.

Each command runs as a child process (stdout and stderr to /dev/null), ``--repeat``
times, the commands interleaved (one round runs each once), so a load that comes and
goes on a shared machine hits them alike; one round before them is not counted (it
warms the page cache and numba's on-disk cache: "warm"). Reported per command: min,
median and max wall seconds, and the median above the baseline's (what the command
costs beyond starting the interpreter). Goals: `emb-hil --help` <= 0.3 s and the warm
paper-fig7 run <= 2.0 s (medians).

`emb-hil` is the console script beside this interpreter when it is there, else
``python -m hil.cli``. The timed commands run without ``PYTHONDONTWRITEBYTECODE``
(some sandboxes set it): "warm" includes Python's own bytecode cache, as on a user's
machine; without it every process compiles the project's sources again (about 0.1 s
each). The figures say whether the variable was set (``bytecode_cache``).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

from hil.outputs import number

NAME = "startup"
HELP = "wall s of `emb-hil --help` and a warm `emb-hil run` vs `python -c pass` (same run)"
GOALS_S = {"help": 0.3, "run": 2.0}
TIMEOUT_S = 300.0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--repeat", **number(1, 100, integer=True), default=5,
                        help="timed rounds (default 5; one more round warms up)")
    parser.add_argument("--scenario", default="paper-fig7",
                        help="scenario of the run (default paper-fig7)")
    parser.add_argument("--duration", **number(0.0, 60.0, lo_open=True, unit="s"), default=0.5,
                        metavar="S", help="simulated seconds of the run (default 0.5)")
    parser.add_argument("--json", metavar="PATH", help="write the figures as JSON")


def emb_hil_argv() -> list[str]:
    """How to start `emb-hil`: the console script beside this interpreter, if any."""
    script = Path(sys.executable).with_name("emb-hil")
    return [str(script)] if script.is_file() else [sys.executable, "-m", "hil.cli"]


def commands(scenario: str, duration_s: float) -> dict[str, list[str]]:
    """Name -> argv of every timed command (the baseline first)."""
    emb = emb_hil_argv()
    return {
        "baseline": [sys.executable, "-c", "pass"],
        "help": [*emb, "--help"],
        "run": [*emb, "run", "--scenario", scenario, "--duration", repr(duration_s), "--quiet"],
    }


def child_env() -> dict[str, str]:
    """The timed commands' environment: this one without ``PYTHONDONTWRITEBYTECODE``."""
    return {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}


def time_once(argv: list[str]) -> float:
    """Wall seconds of one run of ``argv``; RuntimeError if it fails."""
    t0 = time.perf_counter()
    proc = subprocess.run(argv, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                          stderr=subprocess.PIPE, timeout=TIMEOUT_S, env=child_env())
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        last = (proc.stderr.decode(errors="replace").strip().splitlines() or ["?"])[-1]
        raise RuntimeError(f"{' '.join(argv)} exited with {proc.returncode}: {last}")
    return wall


def measure(repeat: int = 5, scenario: str = "paper-fig7",
            duration_s: float = 0.5) -> dict[str, object]:
    """Min / median / max wall seconds of every command over ``repeat`` rounds."""
    cmds = commands(scenario, duration_s)
    for argv in cmds.values():  # warm-up round, not counted
        time_once(argv)
    walls: dict[str, list[float]] = {name: [] for name in cmds}
    for _ in range(repeat):
        for name, argv in cmds.items():
            walls[name].append(time_once(argv))
    base = statistics.median(walls["baseline"])
    figures: dict[str, object] = {
        "repeat": repeat, "scenario": scenario, "duration_s": duration_s,
        "bytecode_cache": ("written (PYTHONDONTWRITEBYTECODE was set here, removed for the "
                           "timed commands)" if "PYTHONDONTWRITEBYTECODE" in os.environ
                           else "written"),
    }
    for name, w in walls.items():
        med = statistics.median(w)
        entry: dict[str, object] = {"argv": cmds[name], "min_s": min(w), "median_s": med,
                                    "max_s": max(w), "walls_s": w}
        if name != "baseline":
            entry["median_over_baseline_s"] = med - base
        if name in GOALS_S:
            entry["goal_s"] = GOALS_S[name]
            entry["goal_met"] = med <= GOALS_S[name]
        figures[name] = entry
    return figures


def run(args: argparse.Namespace) -> int:
    from hil.outputs import OutputWriter

    try:
        figures = measure(args.repeat, args.scenario, args.duration)
    except (RuntimeError, subprocess.TimeoutExpired) as err:
        print(f"emb-hil bench startup: {err}", file=sys.stderr)
        return 1
    print(f"bytecode cache: {figures['bytecode_cache']}")
    for name in ("baseline", "help", "run"):
        f = figures[name]
        assert isinstance(f, dict)
        goal = (f" goal <= {f['goal_s']} s: {'met' if f['goal_met'] else 'NOT met'}"
                if "goal_s" in f else "")
        above = (f" ({f['median_over_baseline_s']:+.3f} s over the baseline)"
                 if "median_over_baseline_s" in f else "")
        print(f"{name:8s} {' '.join(Path(a).name if i == 0 else a for i, a in enumerate(f['argv']))}")
        print(f"         median {f['median_s']:.3f} s (min {f['min_s']:.3f}, max {f['max_s']:.3f}, "
              f"{args.repeat} rounds){above}{goal}")
    outputs = OutputWriter()
    outputs.text("--json", args.json, json.dumps(figures, indent=1) + "\n")
    return outputs.report()
