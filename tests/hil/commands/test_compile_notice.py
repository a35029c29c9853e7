"""The first run after an install says that it compiles the plant (numba), once; a run
that loads the compiled code from the cache says nothing of it. Real `emb-hil`
processes on a fresh, empty numba cache folder (NUMBA_CACHE_DIR)."""

from __future__ import annotations

import os
import subprocess
import sys

from plant._numba_cache import COMPILE_NOTICE


def emb_hil(*args: str, env: dict[str, str], cwd) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "hil.cli", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=600, stdin=subprocess.DEVNULL)


def test_the_first_run_says_it_compiles_and_the_next_ones_do_not(tmp_path):
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba")}
    first = emb_hil("run", "--scenario", "step", "--duration", "0.01", "--quiet",
                    env=env, cwd=tmp_path)
    assert first.returncode == 0, first.stderr
    assert f"plant: {COMPILE_NOTICE}" in first.stderr.splitlines(), first.stderr
    again = emb_hil("run", "--scenario", "step", "--duration", "0.01", "--quiet",
                    env=env, cwd=tmp_path)
    sim = emb_hil("sim", "--scenario", "step", env=env, cwd=tmp_path)
    for proc in (again, sim):
        assert proc.returncode == 0, proc.stderr
        assert "compiling" not in proc.stderr, proc.stderr
    # the open loop records every step: another compiled function, compiled (and said) once
    openloop = emb_hil("openloop", env=env, cwd=tmp_path)
    assert openloop.returncode == 0 and COMPILE_NOTICE in openloop.stderr.splitlines()
    assert COMPILE_NOTICE not in emb_hil("openloop", env=env, cwd=tmp_path).stderr
