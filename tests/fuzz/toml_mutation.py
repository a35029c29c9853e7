"""Shared parts of the TOML loader fuzzers: a mutated-file strategy and the rejection check.

Used by test_fuzz_design.py (fuzzy design) and test_fuzz_params.py (plant parameters):
both start from a shipped, valid TOML file, mutate it line by line, and require the
loader to return its object or raise a one-line :class:`InputError` naming the file.

Not a test module (no ``test_`` prefix). pytest runs with ``--import-mode=importlib``,
so tests/fuzz is neither a package nor on ``sys.path``: each fuzzer loads this file by
its own path (``importlib.util.spec_from_file_location`` next to ``__file__``), which
works from any working directory.
"""

from __future__ import annotations

import string
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TypeVar

from hypothesis import HealthCheck, settings
from hypothesis import strategies as st

from firmware_model.errors import InputError

T = TypeVar("T")

FUZZ = settings(
    max_examples=1500,
    deadline=None,
    derandomize=True,  # the same examples on every CI run; set HYPOTHESIS seeds locally to explore
    suppress_health_check=[HealthCheck.too_slow],
)

#: TOML value literals, well- and ill-formed, including the awkward numbers.
toml_values = st.one_of(
    st.sampled_from(["inf", "-inf", "nan", "+nan", "0", "-0.0", "1e400", "-1e-400", "true",
                     '""', "[]", "{}", "1979-05-27", "0x10", "1_000", "1__0", "01", ".5", "5.",
                     "[1.0, 2.0]", "{ a = 1 }", '"1.5"', "'''x'''", "", "=", "[", "\"\\q\""]),
    st.integers(min_value=-(2**70), max_value=2**70).map(str),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.text(alphabet=string.printable, max_size=12),
)


def value_line_indices(lines: Sequence[str]) -> list[int]:
    """Indices of the ``key = value`` lines of a TOML file (comments excluded)."""
    return [i for i, line in enumerate(lines) if "=" in line and not line.lstrip().startswith("#")]


def mutated_file(valid_lines: Sequence[str]) -> st.SearchStrategy[bytes]:
    """UTF-8 bytes of ``valid_lines`` after 1 to 3 mutations of its value lines: a new
    value from :data:`toml_values`, a deleted, duplicated or inserted line, a random
    key, or the file truncated anywhere."""
    valid = list(valid_lines)
    value_lines = value_line_indices(valid)

    @st.composite
    def _mutated(draw: st.DrawFn) -> bytes:
        lines = list(valid)
        for _ in range(draw(st.integers(1, 3))):
            op = draw(st.sampled_from(["value", "delete", "duplicate", "insert", "truncate", "key"]))
            i = draw(st.sampled_from(value_lines))
            if i >= len(lines):
                continue
            key = lines[i].split("=", 1)[0]
            if op == "value":
                lines[i] = f"{key}= {draw(toml_values)}\n"
            elif op == "delete":
                del lines[i]
            elif op == "duplicate":
                lines.insert(i, lines[i])
            elif op == "insert":
                lines.insert(i, draw(st.text(alphabet=string.printable, max_size=30)) + "\n")
            elif op == "key":
                lines[i] = draw(st.text(alphabet=string.ascii_letters + "_.[]", min_size=1,
                                        max_size=10)) + " = 1.0\n"
            else:
                cut = draw(st.integers(0, len("".join(lines))))
                lines = ["".join(lines)[:cut]]
        return "".join(lines).encode("utf-8")

    return _mutated()


def load_or_reject_in_one_line(load: Callable[[Path], T], path: Path) -> T | None:
    """``load(path)``, or None when it raised an :class:`InputError` whose message is
    one non-empty line naming ``path`` (any other outcome fails the test)."""
    try:
        return load(path)
    except InputError as err:
        message = str(err)
        assert message and "\n" not in message, message
        assert str(path) in message, message
        return None
