"""Leftovers of commands killed with SIGKILL: their temporary directories.

A command that owns a temporary directory removes it on every exit path it can see
(exceptions, SIGINT, SIGTERM); ``kill -9`` leaves it behind. The next command of the same
kind sweeps such directories with :func:`sweep`: in the temp directory, named with its
prefix, owned by this user, not touched for ``STALE_AFTER_S`` and judged dead by the
caller's ``live`` test (e.g. no process of its own alive). Never raises: a sweep is
housekeeping.
"""

from __future__ import annotations

import os
import shutil
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

STALE_AFTER_S = 600.0  # a directory this old whose owners are gone is a leftover


def pid_alive(pid: int) -> bool:
    """True when process ``pid`` exists (also when it belongs to someone else)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:
        return True
    return True


def sweep(prefix: str, live: Callable[[Path], bool], root: str | None = None,
          now_s: float | None = None) -> list[Path]:
    """Remove the stale ``prefix*`` directories (see the module docstring); returns them."""
    removed: list[Path] = []
    base = Path(root if root is not None else tempfile.gettempdir())
    now = time.time() if now_s is None else now_s
    for directory in base.glob(prefix + "*"):
        try:
            if (not directory.is_dir() or directory.stat().st_uid != os.getuid()
                    or now - directory.stat().st_mtime < STALE_AFTER_S or live(directory)):
                continue
            shutil.rmtree(directory)
            removed.append(directory)
        except OSError:
            continue
    return removed
