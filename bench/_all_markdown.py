"""`emb-hil bench all`: rendering the figures into the documents, and writing them.

What lives here: the date line, the README's compact table and its replacement between
the markers ``BEGIN`` and ``END`` (:func:`split_at_markers`), the benchmark page
(``METHOD``, the details, :func:`markdown_page`) and :func:`write_atomic`, the safe
write of any output. The rows come from bench/_all_figures.py.
"""

from __future__ import annotations

import contextlib
import os
import shlex
import tempfile
from pathlib import Path

from bench._all_figures import Figure, figures, get
from firmware_model.errors import InputError

BEGIN = "<!-- bench-table:begin -->"
END = "<!-- bench-table:end -->"
COMMAND = "emb-hil bench all --markdown docs/benchmarks.md --readme README.md"


def split_at_markers(text: str, name: str) -> tuple[str, str, str]:
    """``(head, table, tail)``: ``head`` ends with the begin marker's line, ``tail``
    starts with the end marker's line. Raises InputError unless each marker stands on a
    line of its own exactly once, begin before end."""
    lines = text.splitlines(keepends=True)
    begins = [i for i, line in enumerate(lines) if line.strip() == BEGIN]
    ends = [i for i, line in enumerate(lines) if line.strip() == END]
    if len(begins) != 1 or len(ends) != 1 or begins[0] > ends[0]:
        raise InputError(f"--readme {name}: needs one line {BEGIN} and, after it, one line "
                         f"{END} (found {len(begins)} and {len(ends)})")
    b, e = begins[0], ends[0]
    return "".join(lines[: b + 1]), "".join(lines[b + 1: e]), "".join(lines[e:])


def write_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file in its directory and a rename
    (an existing file keeps its permissions, and is whole at every moment)."""
    if path.exists():
        mode = path.stat().st_mode & 0o7777
    else:
        umask = os.umask(0)
        os.umask(umask)
        mode = 0o666 & ~umask
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as out:
            out.write(text)
            out.flush()
            os.fsync(out.fileno())
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def _met(f: Figure) -> str:
    return "-" if f.met is None else ("met" if f.met else "**missed**")


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def date_line(results: dict, lead: str = "Measured") -> str:
    """When, how and on what the figures were measured (docs/benchmarks.md's one date)."""
    return f"{lead} {results['measured_at']} {_provenance(results)}"


def _provenance(results: dict, load: bool = True) -> str:
    """By which command, on which machine (and its load average) the figures were made."""
    m = results["machine"]
    loadavg = m.get("loadavg_1min")
    load_text = (f", load average {loadavg[0]:.2f} before / {loadavg[1]:.2f} after"
                 if loadavg and load else "")
    cpus = m.get("cpus")
    usable = m.get("usable_cpus")
    cpu_text = f"{cpus} CPUs" + (f" ({usable} usable)" if usable not in (None, cpus) else "")
    model = f" {m['cpu_model']}," if m.get("cpu_model") else ","
    kind = " --quick` (short runs, not fit to quote)" if results.get("quick") else "`"
    return (f"by `emb-hil bench all{kind} on {cpu_text},{model} {m.get('system', '?')}, "
            f"Python {m.get('python', '?')}{load_text}.")


def readme_table(results: dict) -> str:
    """The compact table between the README's markers. The README carries no date: the
    line above the table names the command and the machine, and docs/benchmarks.md
    (the same run) has when and under which conditions."""
    lines = ["Figures " + _provenance(results, load=False)
             + " When, the machine's load and the method: [docs/benchmarks.md](docs/benchmarks.md).",
             "", "| figure | value | baseline | ratio (goal) |", "|---|---|---|---|"]
    for f in figures(results):
        goal = f" (goal {f.goal}: {_met(f)})" if f.goal != "-" else ""
        lines.append(f"| {_cell(f.figure)} | {_cell(f.value)} | {_cell(f.baseline)} | "
                     f"{_cell(f.ratio)}{goal} |")
    return "\n".join(lines) + "\n"


def replace_table(text: str, results: dict, name: str = "README") -> str:
    head, _old, tail = split_at_markers(text, name)
    return head + readme_table(results) + tail


METHOD = """\
## Method

Every figure is measured together with its baseline in the same run, and the table
gives both and their ratio: the machines this runs on are often shared virtual
machines whose speed moves from minute to minute, so an absolute figure says little
alone, and a ratio against a baseline of the same minute says more. Speed is never
asserted by the test suite; the goals are the project's targets, judged here.

The run starts each target as `emb-hil bench TARGET ... --json FILE` (a child process),
one after the other, and reads only their JSON outputs. Each row below names the
command that reproduces it alone; `emb-hil bench TARGET --help` says more.

* **Integer fuzzy step** (`emb-hil bench controller`): microseconds per call of
  `FixedFuzzyController.step`, the paper's table law (the map inside the default `fuzzy-rate`), over shuffled raw force
  errors covering the whole input universe and beyond; median of interleaved rounds.
  Baseline: the float reference controller (`FloatFuzzyController`, exact centroid) on
  the same inputs, in the same rounds. Ratio = float / integer. Goal: <= 5 us.
* **Plant real-time factor** (`emb-hil bench plant`): the paper's Fig. 4 voltage
  profile (0.6 s) as 600 calls of `BrakeCorner.advance(V, 1 ms)` + `sensors()`, the way
  the corner node drives it (numba RK4, 64 steps per ms); median wall time of the
  repeats before and after the baselines. Baseline: real time. Goal: >= 50x.
* **Plant vs solve_ivp at the same accuracy** (same command): the reference is LSODA
  at rtol 1e-8; RK4's error is its largest clamp-force deviation from it, relative to
  the peak. Baseline: LSODA (same compiled right-hand side) at the loosest rtol from
  1e-3 down whose error is no larger than RK4's. Ratio = its wall time / RK4's. Goal:
  >= 100x. The row *restarted every 1 ms* is the way a HIL loop would have to call
  solve_ivp (the voltage may change every period), tightened until as accurate.
* **Lockstep cycle** (`emb-hil bench hil`): `emb-hil run --mode lockstep`'s three
  node processes (corner, ECU, VCU) and the recorder, placed as `--placement split`
  places them, for the scenario's simulated seconds; wall time per 1 ms cycle and
  simulated seconds per wall second. Baseline: the bare round trip of the same bus
  between this process and an echo process, placed and waiting as the loop's corner
  and ECU are, measured before and after the loop (mean of the two medians). Ratio =
  cycle / round trip. Goal: <= 1.25x.
* **The loop's floor** (same command): the same loop, the same frames and placement,
  with null nodes that compute nothing; what the bus, the runners and the scheduler
  cost a cycle before any node works.
* **Default bus vs python-can-remote** (same command, `--compare remote`): the same
  lockstep loop on python-can-remote (its server on 127.0.0.1, relaying every frame).
  Ratio = its cycle / the default bus's cycle. The voltage frames of the two runs
  must be identical (reported below).
* **Realtime ECU jitter and overruns** (same command): `emb-hil run --mode realtime`
  on the default bus, the ECU task on a 1 kHz wall clock at SCHED_FIFO where allowed;
  period jitter p99 and overruns (a cycle whose work ended after its period). Baseline:
  the control, a 1 kHz task with no bus whose fixed work is about the ECU's CPU per
  cycle, run just before for as long: what the machine itself does to a 1 ms task.
  Goal: p99 <= 0.2 ms and 0 overruns. In a minute in which the control task overruns
  too (a shared virtual machine has such minutes), the machine, not the HIL, decides
  the second; it is judged on a quiet or real-time host.

Reproduce everything with `{command}`
(about three minutes; `--quick` for a short check of the tooling, `--from-json FILE`
to render an earlier run's `--json` again).
"""


def _details(results: dict) -> list[str]:
    """A few more lines per target, under the table."""
    t = {k: v["figures"] for k, v in results["targets"].items()}
    p, c, h = t["plant"], t["controller"], t["hil"]
    out = ["### Details", ""]
    versions = results.get("machine", {}).get("versions") or {}
    if versions:
        out.append("* versions: " + ", ".join(f"{k} {v}" for k, v in versions.items()) + ".")
    out.append(f"* plant: RK4 step {p['dt_s'] * 1e6:.3f} us ({p['steps_per_period']} per ms), "
               f"{p['rk4_us_per_period']:.1f} us per 1 ms period; accuracy {p['rk4_rel_force_error']:.2e} "
               f"of the {p['peak_clamp_force_n']:.0f} N peak against LSODA rtol "
               f"{p['reference_rtol']:g}; by CPU time {p['realtime_factor_cpu']:.0f}x real time "
               f"and {p['speedup_vs_ivp_cpu']:.0f}x faster than solve_ivp.")
    cands = ", ".join(f"rtol {x['rtol']:g} {x['wall_s']:.2f} s (error {x['rel_force_error']:.1e})"
                      for x in p.get("ivp_candidates", []))
    if cands:
        out.append(f"* plant, the solve_ivp baselines tried: {cands}.")
    out.append(f"* controller: best round {c['integer_step_us_min']:.3f} us (integer), "
               f"{c['float_reference_us_min']:.1f} us (float); {c['rounds']} rounds.")
    rtt = h.get("bare_round_trip", {})
    if rtt:
        out.append(f"* hil, bare round trips of the default bus: placed by the kernel "
                   f"{get(rtt, 'free_median_ms', 0):.3f} ms, with two more listening clients "
                   f"{get(rtt, 'with_2_listeners.median_ms', 0):.3f} ms, placed alike "
                   f"{get(rtt, 'median_ms', 0):.3f} ms (medians).")
    work = h.get("node_compute_ms_per_cycle")
    if work:
        out.append(f"* hil, the nodes' own work per cycle (one process, no bus): "
                   f"{work['total']:.3f} ms (ECU {work['ecu']:.3f}, corner {work['plant']:.3f}, "
                   f"VCU {work['vcu']:.3f}).")
    anatomy = get(h, "lockstep.anatomy")
    if anatomy:
        out.append(f"* hil, cycle by cycle (medians): a plain cycle {anatomy['plain_median_ms']:.3f} ms, "
                   f"a cycle waiting for the VCU's request {anatomy['request_median_ms']:.3f} ms, "
                   f"the one after {anatomy['after_request_median_ms']:.3f} ms.")
    if "voltage_frames_identical_across_buses" in h:
        out.append(f"* hil: lockstep voltage frames identical across buses: "
                   f"{h['voltage_frames_identical_across_buses']}.")
    rt = h.get("realtime")
    if rt:
        causes = ", ".join(f"{k} {v}" for k, v in (get(rt, "ecu.overrun_causes") or {}).items() if v)
        vs = rt.get("vs_closed_loop", {})
        out.append(f"* hil, realtime ({rt.get('scheduler')}): ECU overruns by cause: "
                   f"{causes or 'none'}; ECU FAULT episodes {rt.get('fault_episodes')}; "
                   f"metrics within the realtime tolerance of the one-process loop: "
                   f"{vs.get('within_tolerance')}.")
    out.append("")
    out.append("| target | options | wall time |")
    out.append("|---|---|---|")
    for name, v in results["targets"].items():
        out.append(f"| {name} | `emb-hil {_cell(shlex.join(v['argv']))}` | {v['wall_s']:.0f} s |")
    return out


def markdown_page(results: dict) -> str:
    """docs/benchmarks.md: method, then results under one date line."""
    rows = figures(results)
    lines = ["# Benchmarks", "",
             f"Generated by `{COMMAND}`", "(bench/_all_markdown.py holds its text): edit that module, not this page.", "",
             METHOD.format(command=COMMAND), "## Results", "",
             date_line(results)]
    if results.get("note"):
        lines.append(results["note"])
    lines += ["", "| figure | value | baseline | ratio | goal | met |", "|---|---|---|---|---|---|"]
    for f in rows:
        lines.append(f"| {_cell(f.figure)} | {_cell(f.value)} | {_cell(f.baseline)} | "
                     f"{_cell(f.ratio)} | {_cell(f.goal)} | {_met(f)} |")
    lines += ["", *_details(results)]
    return "\n".join(lines) + "\n"

