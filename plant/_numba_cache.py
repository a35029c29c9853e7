"""Keep numba's on-disk cache of the plant consistent with its sources.

numba (``cache=True``) invalidates a cached function only when the function's *own*
source file changes. The compiled integrator (plant/integrator.py) inlines the model
(plant/model.py), and the model reads parameter indices frozen from plant/params.py:
an edit to model.py or params.py alone would leave stale machine code in the cache
(silently wrong physics). So: a fingerprint of the three sources is stored beside
the cache; when it differs, the plant's cache files are deleted before any compiled
function is loaded, and numba recompiles (and re-caches) on first use.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

_SOURCES = ("model.py", "integrator.py", "params.py")
#: what a command or node says before the plant's first compiled call when numba has no
#: cache of it yet (plant.integrator.compiled_code_cached)
COMPILE_NOTICE = ("compiling the brake model (numba), once after an install or a change of the "
                  "plant's code; later runs load it from the cache")
_STAMP = "emb_plant_sources.sha1"


def _fingerprint() -> str:
    here = Path(__file__).resolve().parent
    digest = hashlib.sha1()
    for name in _SOURCES:
        digest.update((here / name).read_bytes())
    return digest.hexdigest()


def ensure_fresh(cache_dir: str | os.PathLike) -> None:
    """Delete stale plant cache files in ``cache_dir`` (best effort, never raises)."""
    try:
        cache = Path(cache_dir)
        stamp = cache / _STAMP
        current = _fingerprint()
        if stamp.is_file() and stamp.read_text().strip() == current:
            return
        for pattern in ("model.*.nb[ic]", "integrator.*.nb[ic]"):
            for f in cache.glob(pattern):
                try:
                    f.unlink()
                except OSError:
                    pass
        cache.mkdir(parents=True, exist_ok=True)
        tmp = cache / f"{_STAMP}.{os.getpid()}"
        tmp.write_text(current + "\n")
        os.replace(tmp, stamp)
    except OSError:
        pass
