"""A wheel that works: `python -m build` makes an sdist and a wheel (the wheel built from
the sdist), the wheel installed (not editable) into a fresh virtual environment runs the
commands from a directory that is neither the checkout nor the package.

The source tree (the files git tracks plus new ones it does not ignore, symlinks kept)
is copied into a temporary directory first, so the build's ``build/`` and
``*.egg-info`` never land in the working tree. The build uses
this environment's setuptools (``--no-isolation``, the test extra pins a backend that
needs no ``wheel`` package), and the wheel is installed with ``--no-deps --no-index``:
no network. The fresh environment sees this environment's dependencies through a
``.pth`` line naming its site-packages (a plain path line: the ``.pth`` files there,
among them an editable install's finder, are not run), and the test checks that the
project's own packages are imported from the fresh environment, not from the checkout.
"""

from __future__ import annotations

import json
import os
import shutil
import site
import subprocess
import sys
import sysconfig
import tarfile
import zipfile
from dataclasses import dataclass
from pathlib import Path

import pytest

from firmware_model.com_contract import DEFAULT_DBC_PATH

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("bench", "firmware_model", "hil", "plant")
#: what the commands read at run time, as paths inside the installed packages
RUNTIME_DATA = (
    "firmware_model/dbc/emb.dbc",
    "firmware_model/fuzzy_design.toml",
    "firmware_model/tables/fuzzy_table.json",
    "firmware_model/tables/fuzzy_table.h",
    "firmware_model/tables/stiffness_table.json",
    "plant/data/emb_default.toml",
)
#: not copied into the build's source tree outside a git checkout (what .gitignore lists)
COPY_IGNORE = shutil.ignore_patterns(
    ".git", "__pycache__", "*.egg-info", "build", "dist", ".pytest_cache", ".hypothesis",
    ".grimp_cache", ".venv", "out", "*.nbi", "*.nbc", "*.pyc",
)
BUILD_TIMEOUT_S = 300.0
COMMAND_TIMEOUT_S = 180.0


@dataclass(frozen=True)
class Installed:
    """The built distributions and the fresh environment the wheel is installed into."""

    src: Path
    sdist: Path
    wheel: Path
    venv: Path
    site_packages: Path
    workdir: Path
    env: dict[str, str]

    @property
    def python(self) -> Path:
        """The fresh venv's interpreter."""
        return self.venv / "bin" / "python"

    @property
    def emb_hil(self) -> Path:
        """The console script the wheel installed."""
        return self.venv / "bin" / "emb-hil"


def _run(argv: list[str | Path], *, cwd: Path, env: dict[str, str] | None = None,
         timeout: float = COMMAND_TIMEOUT_S) -> subprocess.CompletedProcess[str]:
    """Run ``argv``, capture its output as text; fail with both streams on exit != 0."""
    proc = subprocess.run([str(a) for a in argv], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=timeout, stdin=subprocess.DEVNULL)
    assert proc.returncode == 0, (
        f"{' '.join(map(str, argv))} exited {proc.returncode}\n"
        f"--- stdout\n{proc.stdout[-4000:]}\n--- stderr\n{proc.stderr[-4000:]}"
    )
    return proc


def _copy_source_tree(dst: Path) -> None:
    """Copy the checkout's files to ``dst`` as a fresh clone would have them (tracked
    plus new, not ignored; symlinks as symlinks). Outside a git checkout: the whole
    tree without what .gitignore lists. Files that vanish meanwhile are skipped."""
    listed = subprocess.run(
        ["git", "-C", str(REPO), "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
        capture_output=True, timeout=60, stdin=subprocess.DEVNULL,
    ) if shutil.which("git") and (REPO / ".git").exists() else None
    if listed is None or listed.returncode != 0:
        shutil.copytree(REPO, dst, symlinks=True, ignore=COPY_IGNORE)
        return
    for rel in sorted(set(filter(None, listed.stdout.decode().split("\0")))):
        src, out = REPO / rel, dst / rel
        out.parent.mkdir(parents=True, exist_ok=True)
        try:
            if src.is_symlink():
                out.symlink_to(os.readlink(src))
            elif src.is_file():
                shutil.copy2(src, out)
        except FileNotFoundError:
            continue


def _dependency_dirs() -> list[str]:
    """This interpreter's site-packages directories (where the dependencies are)."""
    dirs = [*site.getsitepackages(), sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]]
    if site.ENABLE_USER_SITE:
        dirs.append(site.getusersitepackages())
    out: list[str] = []
    for d in dirs:
        if Path(d).is_dir() and d not in out and Path(d).resolve() != REPO:
            out.append(d)
    return out


def _clean_env(venv: Path) -> dict[str, str]:
    """The environment of a command run with the fresh venv: its bin/ first on PATH, no
    variable that would put the checkout or another environment on the import path."""
    env = {k: v for k, v in os.environ.items()
           if k not in ("PYTHONPATH", "PYTHONHOME", "PYTHONSTARTUP", "VIRTUAL_ENV", "PYTHONSAFEPATH")}
    env["PATH"] = f"{venv / 'bin'}{os.pathsep}{env.get('PATH', '')}"
    env["VIRTUAL_ENV"] = str(venv)
    env["PYTHONNOUSERSITE"] = "1"
    env["MPLBACKEND"] = "Agg"
    return env


@pytest.fixture(scope="module")
def installed(tmp_path_factory: pytest.TempPathFactory) -> Installed:
    """Build sdist + wheel from a copy of the tree, install the wheel into a new venv."""
    root = tmp_path_factory.mktemp("wheel")
    src, dist, venv, workdir = root / "src", root / "dist", root / "venv", root / "work"
    _copy_source_tree(src)
    # no options: the sdist first, then the wheel built from the unpacked sdist
    _run([sys.executable, "-m", "build", "--no-isolation", "--outdir", dist, src],
         cwd=root, timeout=BUILD_TIMEOUT_S)
    (sdist,) = dist.glob("emb_hil-*.tar.gz")
    (wheel,) = dist.glob("emb_hil-*.whl")

    _run([sys.executable, "-m", "venv", "--without-pip", venv], cwd=root)
    _run([sys.executable, "-m", "pip", "--python", venv / "bin" / "python", "install",
          "--no-deps", "--no-index", "--no-compile", "--disable-pip-version-check", wheel],
         cwd=root, env=_clean_env(venv), timeout=BUILD_TIMEOUT_S)
    purelib = _run([venv / "bin" / "python", "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                   cwd=root, env=_clean_env(venv)).stdout.strip()
    site_packages = Path(purelib)
    (site_packages / "_emb_hil_test_dependencies.pth").write_text(
        "".join(f"{d}\n" for d in _dependency_dirs()))
    workdir.mkdir()
    return Installed(src, sdist, wheel, venv, site_packages, workdir, _clean_env(venv))


def _wheel_names(wheel: Path) -> set[str]:
    with zipfile.ZipFile(wheel) as zf:
        return set(zf.namelist())


def test_packaged_dbc_is_the_top_level_file() -> None:
    """In the checkout the packaged DBC is a symlink to dbc/emb.dbc: one real file."""
    link = REPO / "firmware_model" / "dbc" / "emb.dbc"
    assert link.is_symlink(), f"{link} must be a symlink to ../../dbc/emb.dbc"
    assert link.resolve() == (REPO / "dbc" / "emb.dbc").resolve()
    assert DEFAULT_DBC_PATH == (REPO / "dbc" / "emb.dbc").resolve()
    assert not (REPO / "can" / "__init__.py").exists(), "can/ must never be a package"


def test_sdist_contents(installed: Installed) -> None:
    """The sdist has the packages, their data and dbc/emb.dbc at the top, no can/."""
    with tarfile.open(installed.sdist) as tf:
        members = {m.name.split("/", 1)[1]: m for m in tf.getmembers() if "/" in m.name}
        for name in (*RUNTIME_DATA, "dbc/emb.dbc", "pyproject.toml", "MANIFEST.in", "README.md"):
            assert name in members, f"{name} missing from {installed.sdist.name}"
        # a copy, not a link: a wheel built from the sdist on any system has the DBC
        dbc = members["firmware_model/dbc/emb.dbc"]
        assert dbc.isfile(), f"firmware_model/dbc/emb.dbc is not a regular file in the sdist ({dbc.type!r})"
        extracted = tf.extractfile(dbc)
        assert extracted is not None and extracted.read() == (REPO / "dbc" / "emb.dbc").read_bytes()
    assert not any(name == "can" or name.startswith("can/") for name in members), "can/ in the sdist"
    for pkg in PACKAGES:
        assert f"{pkg}/__init__.py" in members


def test_wheel_contents(installed: Installed) -> None:
    """The wheel has the four packages, every data file they hold in the tree, the DBC
    equal to dbc/emb.dbc, and nothing else at the top level (no can/, no dbc/)."""
    names = _wheel_names(installed.wheel)
    top = {n.split("/", 1)[0] for n in names}
    dist_info = {t for t in top if t.endswith(".dist-info")}
    assert top - dist_info == set(PACKAGES), f"unexpected top level in the wheel: {sorted(top)}"
    for name in RUNTIME_DATA:
        assert name in names, f"{name} missing from {installed.wheel.name}"
    # every non-Python file of the packages in the source tree is package data in the wheel
    for pkg in PACKAGES:
        for path in (installed.src / pkg).rglob("*"):
            rel = path.relative_to(installed.src).as_posix()
            if path.is_dir() or "__pycache__" in path.parts or path.suffix in (".py", ".pyc", ".nbi", ".nbc"):
                continue
            assert rel in names, f"{rel} is in the tree but not in the wheel (package-data in pyproject.toml)"
    with zipfile.ZipFile(installed.wheel) as zf:
        assert zf.read("firmware_model/dbc/emb.dbc") == (REPO / "dbc" / "emb.dbc").read_bytes()
        entry_points = zf.read(next(n for n in names if n.endswith(".dist-info/entry_points.txt"))).decode()
    assert "emb-hil = hil.cli:main" in entry_points
    assert "[emb_hil.commands]" in entry_points and "[emb_hil.nodes]" in entry_points


def test_installed_packages_are_the_wheels(installed: Installed) -> None:
    """The fresh venv imports the project from its own site-packages (not the checkout,
    not the editable install) and its dependencies from this environment."""
    code = (
        "import json, bench, can, firmware_model, hil, plant\n"
        "from firmware_model.com_contract import DEFAULT_DBC_PATH\n"
        "from plant.params import DEFAULT_PARAMS_PATH\n"
        "from firmware_model.fuzzy_design import DEFAULT_DESIGN_PATH\n"
        "from firmware_model.fuzzy_tables import DEFAULT_TABLE_PATH\n"
        "from firmware_model.stiffness_table import DEFAULT_TABLE_PATH as STIFFNESS\n"
        "paths = [m.__file__ for m in (bench, firmware_model, hil, plant)]\n"
        "data = [str(p) for p in (DEFAULT_DBC_PATH, DEFAULT_PARAMS_PATH, DEFAULT_DESIGN_PATH,\n"
        "                         DEFAULT_TABLE_PATH, STIFFNESS)]\n"
        "print(json.dumps({'packages': paths, 'data': data, 'can': can.__file__}))\n"
    )
    out = json.loads(_run([installed.python, "-c", code], cwd=installed.workdir, env=installed.env).stdout)
    site_packages = installed.site_packages.resolve()
    for path in [*out["packages"], *out["data"]]:
        resolved = Path(path).resolve()
        assert resolved.is_relative_to(site_packages), f"{path} is not inside the fresh venv"
        assert resolved.is_file(), path
        assert not resolved.is_relative_to(REPO), path
    # python-can, not the repository's can/ folder
    assert not Path(out["can"]).resolve().is_relative_to(REPO)


def test_commands_from_another_directory(installed: Installed) -> None:
    """sim, run (a short lockstep scenario on the default bus, with a log and a summary),
    replay of that log, dbc report, fuzzy check, openloop and bench --help: exit 0 and
    output that shows each did its job with the packaged data."""
    cwd, env, exe = installed.workdir, installed.env, installed.emb_hil
    site_packages = str(installed.site_packages)

    sim = _run([exe, "sim", "--scenario", "step", "--controller", "ecu"], cwd=cwd, env=env)
    metrics = json.loads(sim.stdout)
    assert metrics["scenario"] == "step" and metrics["controller"] == "ecu"
    assert 0 < metrics["rise_time_s"] < 0.5, metrics
    if any(n.startswith("firmware_model/_ecu_c") for n in _wheel_names(installed.wheel)):
        # built with a C compiler: the C firmware runs from the wheel, as the Python ECU
        sim_c = _run([exe, "sim", "--scenario", "step", "--controller", "ecu-c"], cwd=cwd, env=env)
        assert json.loads(sim_c.stdout) == {**metrics, "controller": "ecu-c"}

    log, summary_path = cwd / "run.asc", cwd / "run.json"
    _run([exe, "run", "--scenario", "paper-fig7", "--duration", "0.3",
          "--log", log, "--json", summary_path], cwd=cwd, env=env)
    summary = json.loads(summary_path.read_text())
    assert summary["ok"] is True, summary.get("error")
    assert summary["cycles_completed"] == summary["cycles_planned"] == 300
    assert "emb-mesh" in summary["bus"]
    assert log.stat().st_size > 0

    replay = _run([exe, "replay", log, "--into", "ecu"], cwd=cwd, env=env)
    assert "IDENTICAL" in replay.stdout, replay.stdout

    report = _run([exe, "dbc", "report"], cwd=cwd, env=env)
    assert report.stdout.startswith(str(installed.site_packages / "firmware_model" / "dbc" / "emb.dbc"))
    for frame in ("ECU_VoltageCmd", "CORNER_ClampForce", "CORNER_MotorState", "VCU_BrakeRequest", "ECU_Status"):
        assert frame in report.stdout
    assert "OK" in report.stdout.splitlines()[-1]

    check = _run([exe, "fuzzy", "check"], cwd=cwd, env=env)
    assert "ok" in check.stdout and site_packages in check.stdout

    openloop = _run([exe, "openloop", "--profile", "paper-fig4"], cwd=cwd, env=env)
    assert "real-time factor" in openloop.stdout

    bench = _run([exe, "bench", "--help"], cwd=cwd, env=env)
    for target in ("controller", "hil", "plant"):
        assert target in bench.stdout

    # the commands wrote only what they were asked to, into the working directory
    assert sorted(p.name for p in cwd.iterdir()) == ["run.asc", "run.json"]


def test_a_wheel_built_without_a_c_compiler_installs_and_refuses_the_c_ecu_in_one_line(
        installed: Installed, tmp_path: Path) -> None:
    """No C compiler at build time (CC=/bin/false): the optional extension is skipped with
    a warning, the wheel installs and runs the Python ECU, and every way of asking for
    the C ECU is one line naming the reason, exit 2."""
    if not any(n.startswith("firmware_model/_ecu_c") for n in _wheel_names(installed.wheel)):
        pytest.skip("the first wheel was built without the C ECU already (no C compiler here)")
    dist, venv, work = tmp_path / "dist", tmp_path / "venv", tmp_path / "work"
    env = {**os.environ, "CC": "/bin/false", "LDSHARED": "/bin/false"}
    _run([sys.executable, "-m", "build", "--no-isolation", "--wheel", "--outdir", dist,
          installed.src], cwd=tmp_path, env=env, timeout=BUILD_TIMEOUT_S)
    (wheel,) = dist.glob("emb_hil-*.whl")
    assert not any(n.startswith("firmware_model/_ecu_c") for n in _wheel_names(wheel))
    _run([sys.executable, "-m", "venv", "--without-pip", venv], cwd=tmp_path)
    _run([sys.executable, "-m", "pip", "--python", venv / "bin" / "python", "install",
          "--no-deps", "--no-index", "--no-compile", "--disable-pip-version-check", wheel],
         cwd=tmp_path, env=_clean_env(venv), timeout=BUILD_TIMEOUT_S)
    purelib = _run([venv / "bin" / "python", "-c",
                    "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                   cwd=tmp_path, env=_clean_env(venv)).stdout.strip()
    (Path(purelib) / "_emb_hil_test_dependencies.pth").write_text(
        "".join(f"{d}\n" for d in _dependency_dirs()))
    work.mkdir()
    exe, env = venv / "bin" / "emb-hil", _clean_env(venv)
    assert json.loads(_run([exe, "sim", "--scenario", "step", "--controller", "ecu"],
                           cwd=work, env=env).stdout)["controller"] == "ecu"
    for argv in (["sim", "--controller", "ecu-c"], ["run", "--ecu", "c"],
                 ["node", "ecu", "--impl", "c"],
                 ["replay", str(REPO / "can" / "logs" / "paper-fig7.asc"), "--into", "ecu",
                  "--impl", "c"]):
        proc = subprocess.run([str(exe), *argv], cwd=work, env=env, capture_output=True,
                              text=True, timeout=COMMAND_TIMEOUT_S, stdin=subprocess.DEVNULL)
        lines = proc.stderr.strip().splitlines()
        assert proc.returncode == 2 and len(lines) == 1, (argv, proc.stderr)
        assert "the C ECU is not built" in lines[0] and "Traceback" not in proc.stderr, lines
    assert list(work.iterdir()) == []
