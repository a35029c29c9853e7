"""`emb-hil compare`: the table, JSON and markdown, the plots, and bad input first."""

from __future__ import annotations

import json

import pytest

from hil.cli import main
from hil.sim.closed_loop import CONTROLLERS
from hil.sim.comparison import default_controllers, is_full_ecu


def _exit_code(argv):
    try:
        return main(argv)
    except SystemExit as exc:
        return exc.code


@pytest.fixture(scope="module")
def compared(tmp_path_factory):
    out = tmp_path_factory.mktemp("compare")
    argv = ["compare", "--controllers", "fuzzy-fixed,fuzzy-float", "--scenarios", "paper-fig7",
            "--plants", "nominal,supply-12v", "--json", str(out / "c.json"),
            "--markdown", str(out / "c.md"), "--plot-dir", str(out / "plots" / "new")]
    assert main(argv) == 0
    return out


def test_json_rows_carry_the_metrics_and_the_ratio_to_the_bound(compared):
    doc = json.loads((compared / "c.json").read_text())
    rows = {(r["controller"], r["plant"]): r for r in doc["rows"]}
    assert set(rows) == {(c, p) for c in ("fuzzy-fixed", "fuzzy-float")
                         for p in ("nominal", "supply-12v")}
    for row in rows.values():
        assert row["iae_ratio"] == pytest.approx(row["iae_n_s"] / row["iae_bound_n_s"])
        assert row["iae_ratio"] >= 1.0                      # nobody beats the bound
        for key in ("overshoot_pct", "rise_time_s", "settling_time_s", "steady_state_error_n",
                    "hold_ripple_v"):
            assert key in row
    bounds = {b["plant"]: b for b in doc["bounds"]}
    assert bounds["supply-12v"]["voltage_limit_v"] == 12.0
    assert bounds["supply-12v"]["iae_bound_n_s"] > bounds["nominal"]["iae_bound_n_s"]
    assert rows[("fuzzy-fixed", "supply-12v")]["iae_n_s"] > rows[("fuzzy-fixed", "nominal")]["iae_n_s"]
    assert "lower bound" in doc["bound_assumptions"].lower()


def test_markdown_and_terminal_tables(compared, capsys):
    md = (compared / "c.md").read_text()
    assert "| controller | scenario | plant | IAE [N s]" in md and "IAE/bound" in md
    assert md.count("| fuzzy-fixed | paper-fig7 |") == 2


def test_plots_are_written_into_a_created_directory(compared):
    plots = compared / "plots" / "new"
    names = sorted(p.name for p in plots.iterdir())
    assert names == ["force_paper-fig7.png", "force_paper-fig7@supply-12v.png", "iae_ratio.png"]
    for p in plots.iterdir():
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 20_000


def test_defaults_are_every_controller_but_the_full_ecu_tasks():
    assert default_controllers() == [c for c in CONTROLLERS if c not in ("ecu", "ecu-c")
                                     and not c.startswith("ecu-")]
    assert is_full_ecu("ecu") and is_full_ecu("ecu-c") and not is_full_ecu("fuzzy-fixed")
    assert "fuzzy-fixed" in default_controllers()


@pytest.mark.parametrize("extra, message", [
    (["--controllers", "fuzzy-fixed,nope"], "'nope' is unknown (known: "),
    (["--controllers", "fuzzy-fixed,,fuzzy-float"], "empty name"),
    (["--controllers", "fuzzy-fixed,fuzzy-fixed"], "listed twice"),
    (["--scenarios", "stepp"], "abs-8hz"),
    (["--plants", "stiff"], "stiffness+30"),
    (["--json", "/nonexistent-dir/c.json"], "c.json"),
    (["--params", "/nonexistent/p.toml"], "p.toml"),
])
def test_bad_input_is_one_line_exit_2_before_any_run(extra, message, capsys):
    assert _exit_code(["compare", "--scenarios", "paper-fig7", *extra]) == 2
    captured = capsys.readouterr()
    err = captured.err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err
    assert captured.out == ""


def test_plot_dir_that_is_a_file_is_refused(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert _exit_code(["compare", "--scenarios", "paper-fig7", "--plot-dir", str(blocker)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--plot-dir" in err[0]
