"""An on-disk cache of the summary's reference: the one-process closed loop of a run.

The closed loop is deterministic (bit-identical for identical inputs), so its result
for one set of inputs is computed once and read back by every later run with the same
inputs. The key is a SHA-256 over everything the result depends on: the scenario name,
the duration, the ECU period, the controller, the bytes of the parameter and table files
given, and the bytes of every source and data file of the packages that compute it
(firmware_model, plant and hil: the closed loop reaches into hil.nodes for the VCU's
packer and into hil.run for how the ECU is built). Editing any of them gives a new key,
so a stale entry is never read; it is only left to age out. The sources are hashed once
per process (the code a process runs is the code it imported).

Where: ``$EMB_HIL_CACHE_DIR``, else ``$XDG_CACHE_HOME/emb-hil``, else
``~/.cache/emb-hil``; entries are ``reference/<key>.json``, written atomically (a
temporary file renamed into place), at most :data:`MAX_ENTRIES` of them (the oldest
of this cache's own entries are removed first). The cache is an optimisation only: a
directory that cannot be written, a full disk or an entry that does not parse gives a
computed result, never an error. An entry carries its key and is used only when the
key and every field's type match.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import re
from collections.abc import Callable
from pathlib import Path

import firmware_model
import plant

from hil.nodes.factory import NodeOptions

#: (voltage raw per cycle, measured force raw per cycle, ECU_VoltageCmd payloads)
Reference = tuple[list[int], list[int], list[bytes]]

CACHE_ENV = "EMB_HIL_CACHE_DIR"
FORMAT = "emb-hil-reference-closed-loop-1"
MAX_ENTRIES = 64
_ENTRY = re.compile(r"^[0-9a-f]{64}\.json$")
_HIL_DIR = Path(__file__).resolve().parent.parent
_SOURCE_SUFFIXES = (".py", ".json", ".toml", ".dbc")


def cache_dir() -> Path:
    """The directory of the cached references (see the module docstring)."""
    explicit = os.environ.get(CACHE_ENV)
    if explicit:
        return Path(explicit) / "reference"
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "emb-hil" / "reference"


def _source_files() -> list[Path]:
    roots = [Path(firmware_model.__file__).resolve().parent, Path(plant.__file__).resolve().parent,
             _HIL_DIR]
    return sorted(p for root in roots for p in root.rglob("*")
                  if p.suffix in _SOURCE_SUFFIXES and p.is_file())


@functools.cache
def _sources_digest() -> bytes:
    """SHA-256 over the names and bytes of :func:`_source_files` (once per process)."""
    digest = hashlib.sha256()
    root = Path(firmware_model.__file__).resolve().parent.parent
    for path in _source_files():
        digest.update(str(path.relative_to(root) if path.is_relative_to(root) else path).encode())
        digest.update(hashlib.sha256(path.read_bytes()).digest())
    return digest.digest()


def reference_key(options: NodeOptions) -> str:
    """The SHA-256 (hex) of every input of the reference closed loop of ``options``."""
    digest = hashlib.sha256(FORMAT.encode())
    digest.update(json.dumps([options.scenario, options.duration_s, options.period_s,
                              options.cycles, options.controller]).encode())
    for given in (options.params_path, options.tables_path):
        digest.update(b"\0" if given is None else b"\1" + Path(given).read_bytes())
    digest.update(_sources_digest())
    return digest.hexdigest()


def _load(path: Path, key: str) -> Reference | None:
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
        if doc.get("format") != FORMAT or doc.get("key") != key:
            return None
        voltage, force, frames = doc["voltage_raw"], doc["force_raw"], doc["voltage_frames"]
        if not (all(type(v) is int for v in voltage) and all(type(f) is int for f in force)
                and all(type(h) is str for h in frames)):
            return None
        return list(voltage), list(force), [bytes.fromhex(h) for h in frames]
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return None


def _store(directory: Path, key: str, ref: Reference) -> None:
    voltage, force, frames = ref
    doc = {"format": FORMAT, "key": key, "voltage_raw": voltage, "force_raw": force,
           "voltage_frames": [f.hex() for f in frames]}
    tmp = directory / f".{key}.{os.getpid()}.tmp"
    try:
        directory.mkdir(parents=True, exist_ok=True)
        tmp.write_text(json.dumps(doc), encoding="utf-8")
        os.replace(tmp, directory / f"{key}.json")
        entries = sorted((p for p in directory.iterdir() if _ENTRY.match(p.name)),
                         key=lambda p: p.stat().st_mtime)
        for old in entries[:-MAX_ENTRIES]:
            old.unlink()
    except OSError:
        try:
            tmp.unlink()
        except OSError:
            pass


def cached_reference(options: NodeOptions, compute: Callable[[NodeOptions], Reference]) -> Reference:
    """The reference of ``options`` from the cache, else ``compute(options)`` (then stored)."""
    try:
        key = reference_key(options)
    except OSError:
        return compute(options)
    directory = cache_dir()
    found = _load(directory / f"{key}.json", key)
    if found is not None:
        return found
    ref = compute(options)
    _store(directory, key, ref)
    return ref
