"""Fuzzing the project's DBC loader (firmware_model.com_contract.load_contract).

Mutations of the real dbc/emb.dbc: numbers changed, lines deleted, duplicated or cut,
tokens inserted. Every file gives a Contract or a one-line InputError naming it.
"""

from __future__ import annotations

import itertools
import re
import string
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from firmware_model.com_contract import DEFAULT_DBC_PATH, Contract, load_contract
from firmware_model.errors import InputError

FUZZ = settings(
    max_examples=800,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow],
)

LINES = DEFAULT_DBC_PATH.read_text(encoding="utf-8").splitlines(keepends=True)
INTERESTING = [i for i, line in enumerate(LINES) if line.startswith((" SG_", "BO_", "BA_ ", "VAL_", "BU_"))]
NUMBER = re.compile(r"-?\d+(\.\d+)?")
_names = itertools.count()

numbers = st.one_of(
    st.sampled_from(["0", "-1", "65", "64", "63", "7", "8", "9", "2048", "4294967296", "1e309", "0.5", "-0"]),
    st.integers(-(2**40), 2**40).map(str),
)
tokens = st.sampled_from(['"', ";", ":", "|", "@", "(", ")", "[", "]", ",", "+", "-", "BO_", "SG_", "x", "\t", "  "])


@st.composite
def mutated_dbc(draw: st.DrawFn) -> str:
    lines = list(LINES)
    for _ in range(draw(st.integers(1, 3))):
        i = draw(st.sampled_from(INTERESTING))
        if i >= len(lines):
            continue
        op = draw(st.sampled_from(["number", "number", "delete", "duplicate", "cut", "token", "text"]))
        line = lines[i]
        if op == "number":
            found = list(NUMBER.finditer(line))
            if found:
                m = draw(st.sampled_from(found))
                lines[i] = line[: m.start()] + draw(numbers) + line[m.end() :]
        elif op == "delete":
            del lines[i]
        elif op == "duplicate":
            lines.insert(i, line)
        elif op == "cut":
            lines[i] = line[: draw(st.integers(0, len(line)))] + "\n"
        elif op == "token":
            pos = draw(st.integers(0, len(line)))
            lines[i] = line[:pos] + draw(tokens) + line[pos:]
        else:
            lines[i] = draw(st.text(alphabet=string.printable, max_size=40)) + "\n"
    return "".join(lines)


@pytest.fixture(scope="module")
def fuzz_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("fuzz_dbc")


def _check(path: Path) -> None:
    try:
        contract = load_contract(path)
    except InputError as err:
        message = str(err)
        assert message and "\n" not in message, message
        assert path.name in message, message
        return
    assert isinstance(contract, Contract) and contract.frames
    for layout in contract.frames:
        assert 2 <= layout.dlc <= 8 and 0 <= layout.frame_id <= 0x7FF
        assert len(layout.data_id_list) == 16


def test_unmutated_dbc_loads(fuzz_dir: Path) -> None:
    path = fuzz_dir / "ok.dbc"
    path.write_text("".join(LINES), encoding="utf-8")
    assert len(load_contract(path).frames) == 5


@FUZZ
@given(text=mutated_dbc())
def test_mutated_dbc_loads_or_is_rejected_in_one_line(fuzz_dir: Path, text: str) -> None:
    # a fresh name per example: the loader caches by (path, mtime)
    path = fuzz_dir / f"m{next(_names)}.dbc"
    path.write_text(text, encoding="utf-8")
    _check(path)


@settings(FUZZ, max_examples=200)
@given(content=st.binary(max_size=300))
def test_random_bytes_as_dbc_are_rejected_in_one_line(fuzz_dir: Path, content: bytes) -> None:
    path = fuzz_dir / f"r{next(_names)}.dbc"
    path.write_bytes(content)
    with pytest.raises(InputError) as info:
        load_contract(path)
    assert "\n" not in str(info.value) and path.name in str(info.value)
