"""Loading and validating the fuzzy design file."""

from __future__ import annotations

import re

import pytest

from firmware_model.errors import InputError
from firmware_model.fuzzy_design import SET_NAMES, load_design, parse_design

TEXT = """[inference]
implication = "min"
aggregation = "max"
defuzzification = "centroid"

[input]
name = "clamp_force_error"   # request - measured, N (raw LSB 1 N, firmware_model/scaling.py)
unit = "N"
universe = [-3000.0, 3000.0]

[input.sets]
NB = [-6000.0, -3000.0, -1200.0]
NM = [-3000.0, -1200.0, -400.0]
NS = [-1200.0, -400.0, 0.0]
ZE = [-400.0, 0.0, 400.0]
PS = [0.0, 400.0, 1200.0]
PM = [400.0, 1200.0, 3000.0]
PB = [1200.0, 3000.0, 6000.0]

[output]
name = "motor_voltage"       # V (raw LSB 0.01 V, valid +-24 V)
unit = "V"
universe = [-24.0, 24.0]

[output.sets]
NB = [-32.0, -24.0, -8.0]
NM = [-16.0, -8.0, -3.0]
NS = [-8.0, -3.0, 0.0]
ZE = [-3.0, 0.0, 3.0]
PS = [0.0, 3.0, 8.0]
PM = [3.0, 8.0, 16.0]
PB = [8.0, 24.0, 32.0]

[rules]
NB = "NB"
NM = "NM"
NS = "NS"
ZE = "ZE"
PS = "PS"
PM = "PM"
PB = "PB"

[table]
frac_bits = 8              # entry = voltage raw (0.01 V) * 2^8
interp_budget_lsb = 0.25   # largest interpolation error the breakpoint spacing may cause
max_spacing_log2 = 10      # coarsest breakpoint spacing tried: 2^10 N
"""


def _with(old: str, new: str, text: str = TEXT) -> str:
    assert old in text, old
    return text.replace(old, new, 1)


def _set_line(var_header: str, name: str) -> str:
    block = TEXT.split(var_header, 1)[1]
    return re.search(rf"^{name} = \[.*\]$", block, re.M).group(0)


def test_default_design_loads_with_seven_sets_identity_rules_and_mamdani():
    design = load_design()
    assert parse_design(TEXT).input.sets != ()  # the test's own design is valid too
    assert len(design.input.sets) == len(design.output.sets) == 7
    assert design.rules == SET_NAMES
    assert (design.implication, design.aggregation, design.defuzzification) == ("min", "max", "centroid")
    assert design.is_odd_symmetric()


def test_missing_rules_table_means_identity():
    text = TEXT.split("[rules]")[0] + "[table]" + TEXT.split("[table]")[1]
    assert parse_design(text).rules == SET_NAMES


def test_layout_does_not_change_the_hash_but_content_does():
    base = parse_design(TEXT).sha256()
    assert parse_design("# comment\n" + TEXT.replace(" = ", "=")).sha256() == base
    ps = _set_line("[input.sets]", "PS")
    assert parse_design(_with(ps, ps.replace("[0.0,", "[1.0,"))).sha256() != base


@pytest.mark.parametrize(
    "mutate, message",
    [
        (lambda t: t + "\n[[[", "not valid TOML"),
        (lambda t: _with("[output]", "[outputs]", t), "unknown key outputs"),
        (lambda t: _with(_set_line("[input.sets]", "PS"), "PS = [400.0, 0.0, 1200.0]", t), "input.sets.PS"),
        (lambda t: _with(_set_line("[output.sets]", "PM"), "PM = [3.0, 8.0]", t), "output.sets.PM must be [a, b, c]"),
        (lambda t: _with(_set_line("[input.sets]", "ZE"), "ZX = [-400.0, 0.0, 400.0]", t), "unknown set name 'ZX'"),
        (lambda t: _with('PS = "PS"', 'PS = "PX"', t), "rules.PS"),
        (lambda t: _with('PM = "PM"\n', "", t), "incomplete rule table"),
        (lambda t: _with('universe = [-24.0, 24.0]', 'universe = [24.0, -24.0]', t), "unsorted"),
        (lambda t: _with('implication = "min"', 'implication = "prod"', t), "implication"),
        (lambda t: _with('frac_bits = 8', 'frac_bits = 40', t), "table.frac_bits"),
        (lambda t: _with(_set_line("[input.sets]", "PM"), "PM = [400.0, 200.0, 3000.0]", t), "unsorted"),
    ],
)
def test_bad_design_is_one_line_input_error(mutate, message):
    with pytest.raises(InputError) as err:
        parse_design(mutate(TEXT), "bad.toml")
    text = str(err.value)
    assert "\n" not in text and text.startswith("bad.toml: ") and message in text


def test_peaks_out_of_order_are_rejected():
    # NS peak moved above ZE's
    ns = _set_line("[input.sets]", "NS")
    with pytest.raises(InputError, match="peaks unsorted"):
        parse_design(_with(ns, "NS = [-1200.0, 100.0, 300.0]"))


def test_gap_in_input_coverage_is_rejected():
    # ZE and PS no longer overlap: nothing covers 500 N .. 600 N
    ps = _set_line("[input.sets]", "PS")
    with pytest.raises(InputError, match="gap in the coverage"):
        parse_design(_with(ps, "PS = [600.0, 700.0, 1200.0]"))


def test_touching_feet_leave_a_one_point_gap_that_is_rejected():
    # ZE ends at 400 where PS starts: membership 0 exactly at 400 N
    ps = _set_line("[input.sets]", "PS")
    with pytest.raises(InputError, match="gap in the coverage at 400"):
        parse_design(_with(ps, "PS = [400.0, 800.0, 1200.0]"))


def test_universe_edge_not_covered_is_rejected():
    nb = _set_line("[input.sets]", "NB")
    with pytest.raises(InputError, match="gap in the coverage at -3000"):
        parse_design(_with(nb, "NB = [-2900.0, -2000.0, -1200.0]"))


def test_output_set_outside_the_universe_is_rejected():
    pb = _set_line("[output.sets]", "PB")
    with pytest.raises(InputError, match="PB has no area"):
        parse_design(_with(pb, "PB = [24.0, 30.0, 40.0]"))


def test_unreadable_file_is_input_error(tmp_path):
    with pytest.raises(InputError, match="cannot read design file"):
        load_design(tmp_path / "missing.toml")
