"""Reading a generated lookup-table file (JSON) at start-up: one set of checks.

Both ECU tables (the fuzzy controller's, :mod:`firmware_model.fuzzy_tables`, and the
stiffness curve, :mod:`firmware_model.stiffness_table`) are JSON documents with a
``format`` name, a ``version``, integer fields, an integer ``values`` list and a
``crc32`` over their byte image. Each failure is an :class:`InputError` naming the
file and what is wrong (one line, exit 2 from the CLI).
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from pathlib import Path

from firmware_model.errors import InputError


def read_table_doc(path: Path, what: str, table_format: str, version: int,
                   int_fields: Iterable[str]) -> dict:
    """The parsed document, with ``int_fields`` and ``values`` checked to be integers."""
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (FileNotFoundError, IsADirectoryError, PermissionError) as err:
        raise InputError(f"{path}: cannot read {what} ({err.__class__.__name__})") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise InputError(f"{path}: not a valid JSON {what} ({err})") from None
    if not isinstance(doc, dict) or doc.get("format") != table_format:
        raise InputError(f"{path}: not an {table_format} file")
    if doc.get("version") != version:
        raise InputError(f"{path}: table version {doc.get('version')!r}, expected {version}")
    for key in int_fields:
        if type(doc.get(key)) is not int:
            raise InputError(f"{path}: {key} must be an integer")
    values = doc.get("values")
    if not isinstance(values, list) or not all(type(v) is int for v in values):
        raise InputError(f"{path}: values must be a list of integers")
    return doc


def check_crc32(path: Path, doc: dict, computed: int) -> None:
    """The document's ``crc32`` (hex text) must equal ``computed``."""
    try:
        stored = int(str(doc.get("crc32")), 16)
    except ValueError:
        raise InputError(f"{path}: crc32 {doc.get('crc32')!r} is not a hex number") from None
    if stored != computed:
        raise InputError(f"{path}: checksum mismatch (stored 0x{stored:08X}, "
                         f"computed 0x{computed:08X}): the table is corrupt")
