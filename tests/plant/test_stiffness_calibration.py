"""The stiffness calibration table: built from the plant's parameter file, checked on load."""

from __future__ import annotations

import ast
import inspect
import json
import textwrap

import pytest

from firmware_model.errors import InputError
from firmware_model.stiffness_table import DEFAULT_TABLE_PATH, INTERP_BUDGET_N, StiffnessTable, load_table
from plant.calibration import build_table, main
from plant.model import pack_params, pad_force_n
from plant.params import DEFAULT_PARAMS_PATH, load_params


@pytest.fixture(scope="module")
def built() -> tuple[StiffnessTable, dict]:
    return build_table()


def test_packaged_artifact_equals_a_fresh_build_of_the_packaged_params(built) -> None:  # noqa: ANN001
    table, _ = built
    packaged = load_table()
    assert packaged == table  # entries, layout and the params file's SHA-256


def test_lookup_follows_the_plants_pad_law_within_the_budget(built) -> None:  # noqa: ANN001
    table, figures = built
    params = load_params()
    packed = pack_params(params)
    worst = 0.0
    for z in range(table.origin_raw - 100, table.end_raw + 100, 7):
        exact = min(50_000.0, float(pad_force_n(z * 1e-7, 0.0, packed)))
        worst = max(worst, abs(table.force_raw(z) - exact))
    assert worst <= INTERP_BUDGET_N and figures["max_interp_error_n"] <= INTERP_BUDGET_N
    assert table.force_raw(-30_000) == 0 and table.force_raw(30_000) == 50_000
    # the linear pad: K_pad x 1.6 um per breakpoint
    assert table.values[5] - table.values[4] == round(params.pad_n_per_m * 16e-7)


def test_lookup_is_integer_only() -> None:
    src = textwrap.dedent(inspect.getsource(StiffnessTable.force_raw))
    tree = ast.parse(src)
    assert not [n for n in ast.walk(tree) if isinstance(n, ast.Constant) and isinstance(n.value, float)]
    assert not [n for n in ast.walk(tree) if isinstance(n, ast.BinOp) and isinstance(n.op, ast.Div)]


def _doc() -> dict:
    return json.loads(DEFAULT_TABLE_PATH.read_text(encoding="utf-8"))


def test_corrupted_entry_fails_the_checksum(tmp_path) -> None:  # noqa: ANN001
    doc = _doc()
    doc["values"][10] += 1
    path = tmp_path / "t.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(InputError, match="checksum mismatch"):
        load_table(path)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda d: d.update(format="x"), "not an emb-hil-stiffness-table"),
        (lambda d: d.update(version=2), "version"),
        (lambda d: d.update(origin_raw="0"), "origin_raw must be an integer"),
        (lambda d: d.update(values=[1.5, 2]), "values must be a list of integers"),
        (lambda d: d.update(crc32="zz"), "not a hex number"),
    ],
)
def test_malformed_table_is_input_error(tmp_path, change, message: str) -> None:  # noqa: ANN001
    doc = _doc()
    change(doc)
    path = tmp_path / "t.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(InputError, match=message):
        load_table(path)


def test_decreasing_entries_are_rejected_even_with_a_matching_crc(tmp_path) -> None:  # noqa: ANN001
    doc = _doc()
    doc["values"][10], doc["values"][11] = doc["values"][11], doc["values"][10]
    bad = StiffnessTable(doc["origin_raw"], doc["spacing_log2"], tuple(doc["values"]), doc["params_sha256"])
    doc["crc32"] = f"0x{bad.crc32:08X}"
    path = tmp_path / "t.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(InputError, match="must not decrease"):
        load_table(path)


def test_unreadable_file_is_input_error(tmp_path) -> None:  # noqa: ANN001
    with pytest.raises(InputError, match="cannot read"):
        load_table(tmp_path / "absent.json")
    (tmp_path / "x.json").write_text("{")
    with pytest.raises(InputError, match="not a valid JSON"):
        load_table(tmp_path / "x.json")


def test_build_cli_writes_a_loadable_table_from_another_params_file(tmp_path, capsys) -> None:  # noqa: ANN001
    text = DEFAULT_PARAMS_PATH.read_text(encoding="utf-8")
    stiffer = tmp_path / "stiff.toml"
    stiffer.write_text(text.replace("pad_n_per_m = 1.2e8", "pad_n_per_m = 2.4e8"), encoding="utf-8")
    out = tmp_path / "stiff.json"
    assert main(["build", str(stiffer), str(out)]) == 0
    assert "entries" in capsys.readouterr().out
    table = load_table(out)
    assert table.params_sha256 != load_table().params_sha256
    default = load_table()
    assert table.spacing_log2 < default.spacing_log2  # the kink needs finer breakpoints
    slope = table.force_raw(5000) - table.force_raw(4900)  # 10 um deep in contact
    assert slope == 2 * (default.force_raw(5000) - default.force_raw(4900)) == 2400
    assert main(["nonsense"]) == 2
    assert main(["build", str(tmp_path / "absent.toml"), str(out)]) == 2
