"""The layers of the packages, checked by import-linter (`lint-imports`) with the
contracts under ``[tool.importlinter]`` in pyproject.toml: the tree keeps every
contract, and a copy of the packages with one violating import breaks exactly the
contract that forbids it (so the contracts are not vacuous).

`lint-imports` runs with ``--no-cache`` (no ``.grimp_cache`` is written) and with
``PYTHONPATH`` set to the tree it checks, so the copy's packages, not the checkout's,
are the ones analysed.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PYPROJECT = REPO / "pyproject.toml"
PACKAGES = ("bench", "firmware_model", "hil", "plant")
TIMEOUT_S = 120.0


def _contract_names() -> list[str]:
    """The contracts' names, in the order of pyproject.toml."""
    config = tomllib.loads(PYPROJECT.read_text(encoding="utf-8"))
    return [c["name"] for c in config["tool"]["importlinter"]["contracts"]]


def _lint_imports_executable() -> str:
    """`lint-imports` of this environment (beside this interpreter, else on PATH)."""
    beside = Path(sys.executable).with_name("lint-imports")
    if beside.is_file():
        return str(beside)
    found = shutil.which("lint-imports")
    assert found, "lint-imports not found: install the test extra (pip install -e '.[test]')"
    return found


def lint_imports(root: Path) -> subprocess.CompletedProcess[str]:
    """Run `lint-imports` on the packages under ``root`` with ``root/pyproject.toml``."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env.update(PYTHONPATH=str(root), COLUMNS="250", NO_COLOR="1")
    return subprocess.run(
        [_lint_imports_executable(), "--no-cache", "--no-logo", str(root / "pyproject.toml")],
        cwd=root, env=env, capture_output=True, text=True, timeout=TIMEOUT_S, stdin=subprocess.DEVNULL,
    )


def _tally(output: str) -> tuple[int, int]:
    """(kept, broken) from the closing ``Contracts: N kept, M broken.`` line."""
    m = re.search(r"Contracts: (\d+) kept, (\d+) broken\.", output)
    assert m, f"no contract tally in the output:\n{output}"
    return int(m.group(1)), int(m.group(2))


def _status(output: str, name: str) -> str:
    """KEPT or BROKEN, as reported for contract ``name``."""
    m = re.search(re.escape(name) + r"\s+(KEPT|BROKEN)", output)
    assert m, f"contract {name!r} not reported:\n{output}"
    return m.group(1)


def test_tree_keeps_every_contract() -> None:
    """The packages as they are: every contract kept, none broken."""
    proc = lint_imports(REPO)
    out = proc.stdout + proc.stderr
    names = _contract_names()
    assert proc.returncode == 0, out
    assert _tally(out) == (len(names), 0), out
    for name in names:
        assert _status(out, name) == "KEPT", out


#: (file to edit, import line to append, index of the contract it breaks, text of the report)
VIOLATIONS = {
    "ecu-imports-plant": ("firmware_model/ecu.py", "import plant.model", 0,
                          "firmware_model.ecu -> plant.model"),
    "timing-imports-cli": ("hil/timing/clock.py", "import hil.cli", 1,
                           "hil.timing.clock -> hil.cli"),
    "crc-e2e-cycle": ("firmware_model/crc.py", "import firmware_model.e2e", 2,
                      "No cycles are allowed in firmware_model"),
}


@pytest.mark.parametrize("case", sorted(VIOLATIONS))
def test_one_violating_import_breaks_its_contract(case: str, tmp_path: Path) -> None:
    """A copy of the four packages with one import that a contract forbids (a lower
    layer importing a higher one, a folder of hil importing the command line, a cycle
    between two modules of the ECU): lint-imports exits 1, names that import, and
    reports exactly that contract broken."""
    relpath, line, index, evidence = VIOLATIONS[case]
    for pkg in PACKAGES:
        shutil.copytree(REPO / pkg, tmp_path / pkg, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy2(PYPROJECT, tmp_path / "pyproject.toml")
    target = tmp_path / relpath
    target.write_text(target.read_text(encoding="utf-8") + f"\n{line}  # the violation under test\n",
                      encoding="utf-8")

    proc = lint_imports(tmp_path)
    out = proc.stdout + proc.stderr
    names = _contract_names()
    assert proc.returncode == 1, out
    assert _tally(out) == (len(names) - 1, 1), out
    for i, name in enumerate(names):
        assert _status(out, name) == ("BROKEN" if i == index else "KEPT"), out
    assert evidence in out, out
    assert not (tmp_path / ".grimp_cache").exists()
