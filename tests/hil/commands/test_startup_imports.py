"""Commands import what they use: the help needs no numeric library, no bus library and
no plotting library, the ECU and VCU processes no numba (what start-up costs is
measured by `emb-hil bench startup`, not here)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

HEAVY = ("numpy", "numba", "scipy", "matplotlib", "can", "cantools", "tqdm")


def heavy_modules_after(code: str) -> list[str]:
    """The HEAVY modules loaded after ``code`` ran in a fresh interpreter."""
    script = (f"import sys\n{code}\n"
              f"print(__import__('json').dumps(sorted(m for m in {HEAVY!r} if m in sys.modules)))")
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=120, stdin=subprocess.DEVNULL)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1])


def cli(argv: list[str]) -> str:
    return ("from hil.cli import main\n"
            f"try:\n    main({argv!r})\nexcept SystemExit:\n    pass")


def test_the_top_level_help_imports_no_heavy_module():
    assert heavy_modules_after(cli(["--help"])) == []


@pytest.mark.parametrize("argv", [["run", "--help"], ["node", "--help"], ["replay", "--help"],
                                  ["faults", "--help"], ["fixedpoint", "--help"]])
def test_a_command_help_imports_no_numba_and_no_matplotlib(argv):
    loaded = heavy_modules_after(cli(argv))
    assert "numba" not in loaded and "matplotlib" not in loaded, loaded


@pytest.mark.parametrize("role", ["ecu", "vcu"])
def test_the_ecu_and_vcu_processes_do_not_import_numba(role):
    loaded = heavy_modules_after(
        "import hil.nodes.main\n"
        "from hil.nodes.factory import NODE_FACTORIES, NodeOptions\n"
        f"NODE_FACTORIES[{role!r}](NodeOptions())")
    assert "numba" not in loaded and "matplotlib" not in loaded, loaded


def test_the_ecu_calibrated_for_other_params_still_builds_its_table(tmp_path):
    """With --params the ECU builds the stiffness table from the plant model (numba then)."""
    from plant.params import DEFAULT_PARAMS_PATH

    params = tmp_path / "p.toml"
    params.write_text(DEFAULT_PARAMS_PATH.read_text())
    loaded = heavy_modules_after(
        "from pathlib import Path\n"
        "from hil.nodes.factory import NODE_FACTORIES, NodeOptions\n"
        f"NODE_FACTORIES['ecu'](NodeOptions(params_path=Path({str(params)!r})))")
    assert "numba" in loaded


def test_a_run_without_a_plot_imports_no_matplotlib(tmp_path):
    loaded = heavy_modules_after(
        f"import os; os.chdir({str(tmp_path)!r})\n"
        + cli(["run", "--duration", "0.01", "--quiet"]))
    assert "matplotlib" not in loaded, loaded
