"""The generated C files (firmware_model/c: ecu_generated.h/.c and the cantools codec
emb.h/.c) are what ``python -m firmware_model.c_gen`` makes from the packaged artifacts,
and ``--check`` catches a stale file, naming it."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

from firmware_model import c_gen

C_DIR = Path(c_gen.OUT_DIR)
GENERATED = (c_gen.GENERATED_H, c_gen.GENERATED_C, c_gen.CODEC_H, c_gen.CODEC_C)


def _check(out: Path | None = None) -> subprocess.CompletedProcess[str]:
    argv = [sys.executable, "-m", "firmware_model.c_gen", "--check"]
    if out is not None:
        argv += ["--out", str(out)]
    return subprocess.run(argv, capture_output=True, text=True, timeout=300)


def _copy(tmp_path: Path) -> Path:
    out = tmp_path / "c"
    out.mkdir()
    for name in GENERATED:
        shutil.copy2(C_DIR / name, out / name)
    return out


def test_the_committed_files_are_up_to_date() -> None:
    proc = _check()
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "up to date" in proc.stdout


def test_a_changed_byte_in_the_table_file_is_stale_and_named(tmp_path: Path) -> None:
    out = _copy(tmp_path)
    path = out / c_gen.GENERATED_C
    text = path.read_text()
    # one digit of the first fuzzy table entry after 0 (3527 -> 3528)
    start = text.index("ECU_DEFAULT_FUZZY_VALUES[")
    m = re.compile(r"\b[1-9]\d*\b").search(text, text.index("{", start))
    assert m is not None
    digit = m.end() - 1
    changed = text[:digit] + str((int(text[digit]) + 1) % 10) + text[digit + 1:]
    assert changed != text and len(changed) == len(text)
    path.write_text(changed)
    proc = _check(out)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert c_gen.GENERATED_C in proc.stdout
    for other in (c_gen.GENERATED_H, c_gen.CODEC_H, c_gen.CODEC_C):
        assert other not in proc.stdout, proc.stdout


def test_only_the_cantools_version_line_is_ignored(tmp_path: Path) -> None:
    out = _copy(tmp_path)
    header = out / c_gen.CODEC_H
    text = header.read_text()
    # another cantools version: still up to date
    other_version = re.sub(r"cantools version \S+", "cantools version 0.0.1", text, count=1)
    assert other_version != text
    header.write_text(other_version)
    proc = _check(out)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    # a changed range limit of the codec: stale, named
    header.write_text(other_version.replace("#define EMB_CORNER_CLAMP_FORCE_FRAME_ID (0xb0u)",
                                            "#define EMB_CORNER_CLAMP_FORCE_FRAME_ID (0xb1u)"))
    proc = _check(out)
    assert proc.returncode == 1 and c_gen.CODEC_H in proc.stdout, proc.stdout


def test_a_missing_file_is_stale(tmp_path: Path) -> None:
    out = _copy(tmp_path)
    (out / c_gen.GENERATED_H).unlink()
    proc = _check(out)
    assert proc.returncode == 1 and c_gen.GENERATED_H in proc.stdout, proc.stdout


def test_the_codec_is_integer_only_and_has_no_generation_time() -> None:
    for name in (c_gen.CODEC_H, c_gen.CODEC_C):
        text = (C_DIR / name).read_text()
        assert not re.search(r"\b(float|double)\b", text), name
        assert "is_in_phys_range" not in text.replace("removed the\n * is_in_phys_range", ""), name
        assert not re.search(r"\b\d{2}:\d{2}:\d{2}\b", text), f"{name} carries a time of day"
        assert "_is_in_range(" in text  # the raw range checks the COM layer uses stay
