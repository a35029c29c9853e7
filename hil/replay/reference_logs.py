"""Regenerate the reference logs under can/logs/ (the replay regression suite's input).

    python -m hil.replay.reference_logs            # (re)write can/logs/ + manifest.json
    python -m hil.replay.reference_logs --check    # regenerate into a temp dir, compare

Each log is recorded by the real multi-process harness: ``emb-hil run --scenario S
--mode lockstep --log can/logs/S.<suffix>`` (three OS processes on the default bus,
emb-mesh; the log is written by hil.logs.writer through
python-can's writers). Lockstep runs are deterministic, so the frames of every
identifier (payloads, in order) of a regenerated log are identical; the timestamps
(wall-clock times of a faster-than-real-time run) and the interleaving of frames
that different senders send in answer to the same frame differ. ``manifest.json`` records
per log the frame digest (:func:`frame_digest`), the frame counts, the scenario and the firmware it was recorded with (the ECU's
controller, table CRC-32, design SHA-256), and checks that the log replays identically into the ECU
and into the plant; ``--check`` regenerates every log and compares the digests.

The formats are mixed on purpose (ASC, BLF, candump .log) so the regression suite also
exercises the readers; the scenarios are the ones of hil.scenarios at full length
(0.5 to 1.3 s of simulated time, 1 100 to 3 000 frames each). One more log is a
real-time run (``--mode realtime``): not reproducible frame for frame (its timing is
the machine's), it is recorded until it replays identically into the ECU with the
``aligned`` rule (a run in which the machine stalled the bus for milliseconds may
not) and pins that rule. Its plant replay's differences are recorded as they come out:
a real-time corner applies a voltage frame that arrived just after its tick one
period later, which a replay cannot see in the log (see hil.replay.plant).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import subprocess
import sys
import tempfile
from collections import Counter
from pathlib import Path

import can

from firmware_model.controllers import DEFAULT_CONTROLLER
from firmware_model.fuzzy_fixed import FixedFuzzyController
from hil.logs.reader import CanLog, read_log

REPO = Path(__file__).resolve().parents[2]
LOG_DIR = REPO / "can" / "logs"
MANIFEST = "manifest.json"

#: (scenario, mode, file name of its reference log; the suffix picks the format)
REFERENCE_LOGS: tuple[tuple[str, str, str], ...] = (
    ("paper-fig7", "lockstep", "paper-fig7.asc"),
    ("step", "lockstep", "step.blf"),
    ("ramp", "lockstep", "ramp.log"),
    ("sine", "lockstep", "sine.blf"),
    ("release", "lockstep", "release.asc"),
    # one real-time recording: its timing is the machine's, so it is not
    # reproducible frame for frame; it pins the `aligned` cycle rule
    ("step", "realtime", "step-realtime.asc"),
)
#: cycle rule that must replay each mode's log identically into the ECU
ECU_RULE = {"lockstep": "sequence", "realtime": "aligned"}
REALTIME_ATTEMPTS = 3


def reference_logs(log_dir: Path = LOG_DIR) -> list[tuple[dict, Path]]:
    """(manifest entry, path) of every reference log listed in the manifest."""
    manifest = json.loads((log_dir / MANIFEST).read_text())
    return [(entry, log_dir / entry["file"]) for entry in manifest["logs"]]


def frame_digest(log: CanLog) -> str:
    """SHA-256 over every frame as ``id (4 bytes LE) | length | payload``, grouped by
    identifier (ascending), in log order within one identifier.

    Grouping makes it independent of how the frames of different senders interleave
    on the bus where nothing orders them (in lockstep the ECU's ECU_Status of cycle k
    and the corner's sensor frames of cycle k + 1 both follow ECU_VoltageCmd of cycle
    k); within one identifier the order is the sender's.
    """
    h = hashlib.sha256()
    for f in sorted(log.frames, key=lambda f: (f.arbitration_id, f.index)):
        h.update(f.arbitration_id.to_bytes(4, "little") + bytes([len(f.data)]) + f.data)
    return h.hexdigest()


def record(scenario: str, mode: str, path: Path) -> None:
    """Run ``emb-hil run`` in ``mode`` on the default bus, logging to ``path``."""
    cmd = [sys.executable, "-m", "hil.cli", "run", "--scenario", scenario,
           "--mode", mode, "--log", str(path), "--quiet"]
    done = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=300)
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)}: exit {done.returncode}: {done.stderr.strip()[-400:]}")


def describe(scenario: str, mode: str, path: Path) -> dict:
    """Manifest entry of one log; replays it into the ECU and the plant as a check."""
    from hil.replay.ecu import replay_into_ecu
    from hil.replay.plant import replay_into_plant

    log = read_log(path)
    ecu = replay_into_ecu(log, cycle_rule=ECU_RULE[mode])
    plant = replay_into_plant(log)
    table = FixedFuzzyController.load().table
    counts = Counter(f"0x{f.arbitration_id:03X}" for f in log.frames)
    return {
        "file": path.name,
        "scenario": scenario,
        "mode": mode,
        "controller": DEFAULT_CONTROLLER,  # what `emb-hil replay --controller` takes
        "ecu_cycle_rule": ECU_RULE[mode],
        "format": log.format,
        "frames": len(log.frames),
        "frames_per_id": dict(sorted(counts.items())),
        "cycles": ecu.cycles,
        "bytes": path.stat().st_size,
        "frame_digest_sha256": frame_digest(log),
        "table_crc32": f"0x{table.crc32:08X}",
        "design_sha256": table.design_sha256,
        "replay_ecu": {"frames_compared": ecu.frames_compared, "mismatches": ecu.mismatches},
        "replay_plant": {"frames_compared": plant.frames_compared,
                         "mismatches": plant.mismatches},
        "recorded_with": f"emb-hil run --scenario {scenario} --mode {mode} --log {path.name}",
        "python_can": can.__version__,
    }


def write_manifest(out_dir: Path, entries: list[dict]) -> dict:
    manifest = {
        "about": "Reference logs of the scenarios, recorded by `emb-hil run`; regenerate "
        "with `python -m hil.replay.reference_logs` (see its docstring).",
        "logs": entries,
    }
    (out_dir / MANIFEST).write_text(json.dumps(manifest, indent=1) + "\n")
    return manifest


def manifest_only(log_dir: Path) -> dict:
    """Rebuild manifest.json from the logs present (no recording)."""
    entries = [describe(scenario, mode, log_dir / name) for scenario, mode, name in REFERENCE_LOGS]
    return write_manifest(log_dir, entries)


def generate(out_dir: Path) -> dict:
    out_dir.mkdir(parents=True, exist_ok=True)
    entries = []
    for scenario, mode, name in REFERENCE_LOGS:
        path = out_dir / name
        attempts = REALTIME_ATTEMPTS if mode == "realtime" else 1
        for attempt in range(1, attempts + 1):
            print(f"recording {scenario} ({mode}) -> {path}", file=sys.stderr, flush=True)
            record(scenario, mode, path)
            entry = describe(scenario, mode, path)
            plant_must_match = mode == "lockstep"
            if not (entry["replay_ecu"]["mismatches"]
                    or (plant_must_match and entry["replay_plant"]["mismatches"])):
                break
            # a real-time run may see the bus stalled for milliseconds (the machine held a
            # node off); such a run is not a clean reference: record it again
            if attempt == attempts:
                raise SystemExit(f"{path}: the fresh log does not replay identically: {entry}")
        entries.append(entry)
    return write_manifest(out_dir, entries)


def check(log_dir: Path) -> int:
    """Regenerate into a temp dir; 0 when every frame digest equals the manifest's."""
    manifest = json.loads((log_dir / MANIFEST).read_text())
    with tempfile.TemporaryDirectory(prefix="emb-ref-") as tmp:
        fresh = {e["file"]: e for e in generate(Path(tmp))["logs"]}
    bad = 0
    for entry in manifest["logs"]:
        if entry["mode"] != "lockstep":
            continue  # real-time runs are not reproducible frame for frame
        same = fresh[entry["file"]]["frame_digest_sha256"] == entry["frame_digest_sha256"]
        print(f"{entry['file']}: {'identical frames' if same else 'FRAMES DIFFER'}")
        bad += not same
    return 1 if bad else 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m hil.replay.reference_logs",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=LOG_DIR, help="output directory")
    parser.add_argument("--check", action="store_true",
                        help="regenerate into a temp dir and compare with the manifest")
    parser.add_argument("--manifest-only", action="store_true",
                        help="rebuild manifest.json from the logs present, record nothing")
    args = parser.parse_args(argv)
    if args.check:
        return check(args.out)
    if args.manifest_only:
        manifest_only(args.out)
        return 0
    generate(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
