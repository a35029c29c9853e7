"""Suite-wide: the run summary's reference cache (hil/run/reference_cache.py) goes to a
temporary folder of this test session, not to the user's ~/.cache."""

from __future__ import annotations

import os
import shutil
import tempfile

import pytest


@pytest.fixture(scope="session", autouse=True)
def _reference_cache_in_a_temporary_folder():
    folder = tempfile.mkdtemp(prefix="emb-hil-test-cache-")
    previous = os.environ.get("EMB_HIL_CACHE_DIR")
    os.environ["EMB_HIL_CACHE_DIR"] = folder  # inherited by every emb-hil process started
    yield
    if previous is None:
        os.environ.pop("EMB_HIL_CACHE_DIR", None)
    else:
        os.environ["EMB_HIL_CACHE_DIR"] = previous
    shutil.rmtree(folder, ignore_errors=True)
