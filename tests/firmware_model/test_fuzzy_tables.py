"""Table build step, artifacts and the checksum check at load."""

from __future__ import annotations

import json
import re

import pytest

from firmware_model.errors import InputError
from firmware_model.fuzzy_design import DEFAULT_DESIGN_PATH, load_design, parse_design
from firmware_model.fuzzy_fixed import FixedFuzzyController
from firmware_model.fuzzy_tables import DEFAULT_TABLE_PATH, build_table, load_table, write_table
from hil.cli import main


@pytest.fixture(scope="module")
def built():
    return build_table(load_design())


def test_packaged_artifact_equals_a_fresh_build_of_the_packaged_design(built):
    table, _ = built
    assert load_table(DEFAULT_TABLE_PATH, load_design().sha256()) == table


def test_build_respects_the_interpolation_budget_and_the_int32_accumulator(built):
    table, figures = built
    design = load_design()
    assert figures["interp_max_error_lsb"] <= design.table.interp_budget_lsb
    assert max(abs(v) for v in table.values) << (table.spacing_log2 + 1) < 2**31
    assert table.fold_odd and table.origin_raw == 0


def test_c_header_carries_the_same_entries_and_crc(built, tmp_path):
    table, figures = built
    json_path, header_path = write_table(table, figures, "d.toml", tmp_path / "t.json")
    header = header_path.read_text()
    body = header.split("FUZZY_TABLE[FUZZY_TABLE_LEN] = {", 1)[1].split("};", 1)[0]
    assert [int(v) for v in re.findall(r"-?\d+", body)] == list(table.values)
    assert f"0x{table.crc32:08X}u" in header
    assert json.loads(json_path.read_text())["crc32"] == f"0x{table.crc32:08X}"


def test_corrupted_entry_fails_the_checksum(built, tmp_path):
    table, figures = built
    path, _ = write_table(table, figures, "d.toml", tmp_path / "t.json")
    doc = json.loads(path.read_text())
    doc["values"][5] += 1
    path.write_text(json.dumps(doc))
    with pytest.raises(InputError, match="checksum mismatch"):
        FixedFuzzyController.load(path)


def test_changed_header_field_fails_the_checksum(built, tmp_path):
    table, figures = built
    path, _ = write_table(table, figures, "d.toml", tmp_path / "t.json")
    doc = json.loads(path.read_text())
    doc["spacing_log2"] += 1
    path.write_text(json.dumps(doc))
    with pytest.raises(InputError, match="checksum mismatch"):
        load_table(path)


@pytest.mark.parametrize("content, message", [
    ("{not json", "not a valid JSON table"),
    ('{"format": "other"}', "not an emb-hil-fuzzy-table"),
])
def test_malformed_table_file_is_input_error(tmp_path, content, message):
    path = tmp_path / "t.json"
    path.write_text(content)
    with pytest.raises(InputError, match=message):
        load_table(path)


def test_table_from_another_design_is_rejected(built, tmp_path):
    table, figures = built
    path, _ = write_table(table, figures, "d.toml", tmp_path / "t.json")
    other = tmp_path / "other.toml"
    text = DEFAULT_DESIGN_PATH.read_text()
    text = text.replace('frac_bits = 8', 'frac_bits = 7')
    other.write_text(text)
    assert parse_design(text).sha256() != table.design_sha256
    with pytest.raises(InputError, match="different design"):
        FixedFuzzyController.load(path, design_path=other)


def test_cli_build_writes_json_and_header_and_check_accepts_them(tmp_path, capsys):
    out = tmp_path / "tables" / "fuzzy_table.json"
    assert main(["fuzzy", "build", "--out", str(out)]) == 0
    assert out.exists() and out.with_suffix(".h").exists()
    assert main(["fuzzy", "check", "--table", str(out)]) == 0
    doc = json.loads(out.read_text())
    doc["values"][0] = 1
    out.write_text(json.dumps(doc))
    assert main(["fuzzy", "check", "--table", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("emb-hil: error:") and "checksum mismatch" in err and "\n" not in err
