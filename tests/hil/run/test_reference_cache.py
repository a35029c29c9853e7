"""The summary's reference closed loop is computed once per set of inputs, then read back
(hil/run/reference_cache.py): equal results, a new key for any changed input, and a cache
that can only make a run faster, never wrong or failed."""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import pytest

import hil.run.reference_cache as cache
from hil.nodes.factory import NodeOptions
from hil.run.summary_metrics import reference_closed_loop

REPO = Path(__file__).resolve().parents[3]
OPTS = NodeOptions("step", duration_s_override=0.02)


@pytest.fixture
def cache_dir(tmp_path, monkeypatch):
    monkeypatch.setenv(cache.CACHE_ENV, str(tmp_path / "cache"))
    return tmp_path / "cache" / "reference"


class Counting:
    """reference_closed_loop, counting its calls."""

    def __init__(self) -> None:
        self.calls = 0

    def __call__(self, options: NodeOptions) -> cache.Reference:
        self.calls += 1
        return reference_closed_loop(options)


def test_a_second_run_reads_the_reference_the_first_computed(cache_dir):
    compute = Counting()
    first = cache.cached_reference(OPTS, compute)
    second = cache.cached_reference(OPTS, compute)
    assert compute.calls == 1
    assert second == first == reference_closed_loop(OPTS)
    assert [p.name for p in cache_dir.iterdir()] == [f"{cache.reference_key(OPTS)}.json"]


def test_every_input_of_the_closed_loop_changes_the_key(tmp_path):
    params = tmp_path / "p.toml"
    text = (REPO / "plant" / "data" / "emb_default.toml").read_text()
    params.write_text(text)
    keys = {
        cache.reference_key(OPTS),
        cache.reference_key(dataclasses.replace(OPTS, scenario="ramp")),
        cache.reference_key(dataclasses.replace(OPTS, duration_s_override=0.03)),
        cache.reference_key(dataclasses.replace(OPTS, params_path=params)),
    }
    params.write_text(text + "\n# a comment is a change of the file\n")
    keys.add(cache.reference_key(dataclasses.replace(OPTS, params_path=params)))
    assert len(keys) == 5
    assert cache.reference_key(OPTS) == cache.reference_key(dataclasses.replace(OPTS))


def test_a_source_file_of_the_closed_loop_is_part_of_the_key():
    sources = {p.name for p in cache._source_files()}
    for name in ("ecu.py", "com.py", "model.py", "integrator.py", "closed_loop.py",
                 "scenarios.py", "fuzzy_table.json", "emb_default.toml",
                 "vcu.py", "summary_metrics.py"):  # the VCU's packer, how the ECU is built
        assert name in sources, name


@pytest.mark.parametrize("damage", [
    lambda text: text[: len(text) // 2],                   # a half-written file
    lambda text: text.replace('"key": "', '"key": "0'),     # another key
    lambda text: text.replace("[", '["x", ', 1),           # a value of the wrong type
])
def test_a_damaged_entry_is_computed_again_and_replaced(cache_dir, damage):
    compute = Counting()
    good = cache.cached_reference(OPTS, compute)
    entry = cache_dir / f"{cache.reference_key(OPTS)}.json"
    entry.write_text(damage(entry.read_text()))
    assert cache.cached_reference(OPTS, compute) == good
    assert compute.calls == 2
    assert cache.cached_reference(OPTS, compute) == good
    assert compute.calls == 2  # the replaced entry is read again


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into a read-only directory")
def test_a_cache_that_cannot_be_written_gives_the_computed_reference(cache_dir):
    cache_dir.mkdir(parents=True)
    cache_dir.chmod(0o500)
    try:
        compute = Counting()
        assert cache.cached_reference(OPTS, compute) == reference_closed_loop(OPTS)
        assert cache.cached_reference(OPTS, compute) == reference_closed_loop(OPTS)
        assert compute.calls == 2 and list(cache_dir.iterdir()) == []
    finally:
        cache_dir.chmod(0o700)


def test_a_cache_path_that_is_a_file_gives_the_computed_reference(tmp_path, monkeypatch):
    blocker = tmp_path / "not-a-dir"
    blocker.write_text("the user's file\n")
    monkeypatch.setenv(cache.CACHE_ENV, str(blocker))
    compute = Counting()
    assert cache.cached_reference(OPTS, compute) == reference_closed_loop(OPTS)
    assert blocker.read_text() == "the user's file\n"


def test_the_cache_keeps_at_most_max_entries_of_its_own_and_nothing_else(cache_dir, monkeypatch):
    monkeypatch.setattr(cache, "MAX_ENTRIES", 2)
    cache_dir.mkdir(parents=True)
    (cache_dir / "notes.txt").write_text("not an entry\n")
    for ms in (10, 11, 12, 13):
        cache.cached_reference(dataclasses.replace(OPTS, duration_s_override=ms / 1000),
                               reference_closed_loop)
    entries = sorted(p.name for p in cache_dir.iterdir())
    assert "notes.txt" in entries and len(entries) == 3
    assert f"{cache.reference_key(dataclasses.replace(OPTS, duration_s_override=0.013))}.json" in entries
