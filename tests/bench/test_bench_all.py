"""`emb-hil bench all`: a real --quick run of every target, the documents it writes from
their JSON outputs, its refusals of bad input, and its safe writes (no speed asserted)."""

from __future__ import annotations

import json
import os
import platform
import re
import stat
import subprocess
import sys
from datetime import datetime
from pathlib import Path

import pytest

from bench._all_figures import TARGETS, figures
from bench._all_markdown import BEGIN, END, split_at_markers, write_atomic
from bench._all_run import run_target
from firmware_model.errors import InputError
from hil.cli import main
from hil.process.supervisor import Supervisor

REPO = Path(__file__).resolve().parents[2]
DATE = re.compile(r"\d{4}-\d{2}-\d{2}")
README = f"# A user's README\n\nintro line\n{BEGIN}\nthe old table\n{END}\n\ntail line\n"
NOTE = "The machine was shared while measuring."


def bench_all(*args: object, timeout: float = 300) -> subprocess.CompletedProcess:
    """The real command line, as a child process."""
    return subprocess.run([sys.executable, "-m", "hil.cli", "bench", "all", *map(str, args)],
                          cwd=REPO, capture_output=True, text=True, timeout=timeout, check=False)


def bench_all_here(capsys, *args: object) -> tuple[int, str, str]:
    """The same command line in this process (exit code, stdout, stderr)."""
    try:
        code = main(["bench", "all", *map(str, args)])
    except SystemExit as stop:  # argparse's own refusals
        code = stop.code
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    """One real `bench all --quick` run (about half a minute) writing all three files."""
    d = tmp_path_factory.mktemp("bench-all")
    (d / "docs").mkdir()
    readme = d / "README.md"
    readme.write_text(README)
    readme.chmod(0o640)
    proc = bench_all("--quick", "--markdown", d / "docs" / "benchmarks.md", "--readme", readme,
                     "--json", d / "all.json", "--note", NOTE)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return d, proc, json.loads((d / "all.json").read_text())


def test_every_target_ran_with_the_quick_options(quick):
    _d, proc, results = quick
    assert list(results["targets"]) == list(TARGETS)
    for target in TARGETS:
        entry = results["targets"][target]
        assert entry["argv"][:2] == ["bench", target]
        assert entry["figures"] and entry["wall_s"] > 0
        assert f"bench all [{TARGETS.index(target) + 1}/3]: emb-hil bench {target}" in proc.stderr
    hil = results["targets"]["hil"]
    assert hil["argv"][hil["argv"].index("--realtime-duration") + 1] == "1"
    assert hil["figures"]["lockstep"]["cycles"] == 500   # --duration 0.5
    assert results["quick"] is True and results["note"] == NOTE
    m = results["machine"]
    assert m["cpus"] == os.cpu_count() and m["python"] == platform.python_version()
    datetime.strptime(results["measured_at"], "%Y-%m-%d %H:%M UTC")


def test_readme_table_is_replaced_between_the_markers_and_the_rest_kept(quick):
    d, _proc, results = quick
    text = (d / "README.md").read_text()
    head, table, tail = split_at_markers(text, "README")
    assert head == README[: README.index(BEGIN) + len(BEGIN) + 1]
    assert tail == README[README.index(END):]
    assert "the old table" not in table
    assert stat.S_IMODE((d / "README.md").stat().st_mode) == 0o640
    # no date and no measuring note in the README; the run is named, quick runs say so
    assert not DATE.search(table) and NOTE not in table and "--quick" in table
    rows = [line for line in table.splitlines() if line.startswith("| ") and "---" not in line]
    assert rows[0] == "| figure | value | baseline | ratio (goal) |"
    assert len(rows) - 1 == len(figures(results))
    # the figures are the targets' own, each next to its baseline
    c = results["targets"]["controller"]["figures"]
    assert (f"| {c['integer_step_us']:.2f} us | float reference: {c['float_reference_us']:.1f} us "
            f"| {c['speedup_float_over_integer']:.0f}x faster") in table
    h = results["targets"]["hil"]["figures"]
    ratio = h["lockstep"]["cycle_ms"] / h["bare_round_trip"]["median_ms"]
    assert f"| {ratio:.2f}x the round trip (goal <= 1.25x: " in table
    p = results["targets"]["plant"]["figures"]
    assert f"| {p['realtime_factor']:.0f}x real time (goal >= 50x: " in table


def test_markdown_page_has_the_method_then_results_under_one_date(quick):
    d, _proc, results = quick
    page = (d / "docs" / "benchmarks.md").read_text()
    assert page.index("## Method") < page.index("## Results")
    dated = [line for line in page.splitlines() if DATE.search(line)]
    assert len(dated) == 1 and dated[0].startswith(f"Measured {results['measured_at']}")
    assert f"{os.cpu_count()} CPUs" in dated[0] and f"Python {platform.python_version()}" in dated[0]
    assert "--quick" in dated[0] and NOTE in page
    for f in figures(results):
        assert f"| {f.figure} | {f.value} | {f.baseline} | {f.ratio} | {f.goal} |" in page
    for target in TARGETS:  # the command that reproduces each target alone
        assert f"`emb-hil {' '.join(results['targets'][target]['argv'])}`" in page


def test_from_json_renders_the_same_documents_without_measuring(quick, tmp_path, capsys):
    d, _proc, _results = quick
    readme = tmp_path / "README.md"
    readme.write_text(README)
    code, out, err = bench_all_here(capsys, "--from-json", d / "all.json", "--markdown",
                                    tmp_path / "b.md", "--readme", readme, "--note", NOTE)
    assert code == 0, err
    assert "bench all [" not in err and BEGIN not in out and "| figure |" in out
    assert (tmp_path / "b.md").read_text() == (d / "docs" / "benchmarks.md").read_text()
    assert readme.read_text() == (d / "README.md").read_text()


@pytest.mark.parametrize("case", [
    "markdown-missing-dir", "readme-no-markers", "readme-reversed", "readme-missing",
    "same-file", "from-json-not-json", "from-json-lacks-a-figure", "quick-and-from-json",
])
def test_bad_input_is_refused_with_one_line_before_any_work(case, tmp_path, capsys):
    readme = tmp_path / "README.md"
    readme.write_text(README)
    bad = tmp_path / "bad.json"
    args: list[object] = ["--quick"]
    if case == "markdown-missing-dir":
        args += ["--markdown", tmp_path / "no-such-dir" / "b.md"]
    elif case == "readme-no-markers":
        readme.write_text("# README\n\nno markers (an inline " + BEGIN + " does not count)\n" + END + "\n")
        args += ["--readme", readme]
    elif case == "readme-reversed":
        readme.write_text(f"{END}\n{BEGIN}\n")
        args += ["--readme", readme]
    elif case == "readme-missing":
        args += ["--readme", tmp_path / "NO-README.md"]
    elif case == "same-file":
        args += ["--markdown", readme, "--readme", readme]
    elif case == "from-json-not-json":
        bad.write_text("{not json")
        args = ["--from-json", bad, "--readme", readme]
    elif case == "from-json-lacks-a-figure":
        targets = {t: {"argv": ["bench", t], "wall_s": 1.0, "figures": {}} for t in TARGETS}
        bad.write_text(json.dumps({"measured_at": "2000-01-01 00:00 UTC", "machine": {},
                                   "targets": targets}))
        args = ["--from-json", bad, "--readme", readme]
    elif case == "quick-and-from-json":
        args += ["--from-json", bad]
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    code, out, err = bench_all_here(capsys, *args)
    assert code == 2, err
    assert len(err.strip().splitlines()) == 1 and err.startswith("emb-hil"), err
    assert "bench all [" not in err and out == ""  # nothing measured
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before  # nothing written


def test_a_failing_target_is_reported_with_its_error_line(tmp_path):
    argv = ["bench", "controller", "--rounds", "0", "--json", str(tmp_path / "c.json")]
    with Supervisor(tmp_path) as sup, \
            pytest.raises(RuntimeError, match=r"exited with 2: emb-hil: error: --rounds"):
        run_target("controller", argv, sup, 60.0)
    assert not (tmp_path / "c.json").exists()


def test_a_target_over_its_time_limit_is_stopped(tmp_path):
    with Supervisor(tmp_path) as sup:
        with pytest.raises(RuntimeError, match="still running after"):
            run_target("plant", ["bench", "plant", "--json", str(tmp_path / "p.json")], sup, 0.5)
        assert sup.alive() == []


def test_write_atomic_replaces_whole_files_and_keeps_their_mode(tmp_path):
    path = tmp_path / "doc.md"
    path.write_text("old\n")
    path.chmod(0o600)
    write_atomic(path, "new\n")
    assert path.read_text() == "new\n" and stat.S_IMODE(path.stat().st_mode) == 0o600
    with pytest.raises(UnicodeEncodeError):  # fails mid-write: the old file stays whole
        write_atomic(path, "half written \ud800")
    assert path.read_text() == "new\n"
    assert [p.name for p in tmp_path.iterdir()] == ["doc.md"]  # no temporary left


def test_markers_must_stand_on_lines_of_their_own():
    head, table, tail = split_at_markers(f"a\n  {BEGIN}\nt\n{END}\nb\n", "R")
    assert (head, table, tail) == (f"a\n  {BEGIN}\n", "t\n", f"{END}\nb\n")
    for text in (f"a {BEGIN} b\n{END}\n", f"{BEGIN}\n{BEGIN}\n{END}\n", f"{BEGIN}\n"):
        with pytest.raises(InputError):
            split_at_markers(text, "R")


def test_the_repository_readme_is_a_users_document_with_the_generated_table():
    text = (REPO / "README.md").read_text()
    assert len(text.splitlines()) <= 250
    _head, table, _tail = split_at_markers(text, "README.md")
    assert not DATE.search(text)  # no date in the README: docs/benchmarks.md has it
    assert "`emb-hil bench all" in table and "docs/benchmarks.md" in table
    block = re.search(r"## Quick start\s*```bash\n(.*?)```", text, re.DOTALL).group(1)
    assert len([line for line in block.splitlines() if line.strip()]) == 2
    page = (REPO / "docs" / "benchmarks.md").read_text()
    assert len([line for line in page.splitlines() if DATE.search(line)]) == 1
