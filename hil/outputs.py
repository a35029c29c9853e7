"""A command's inputs and outputs: checked before any work, written so that one failed
output costs nothing else.

Every command (`emb-hil run`, `sim`, `openloop`, `replay`, `faults`, `fixedpoint`,
`fuzzy`, `node` and the `bench` targets) names its files in a :class:`PathCheck` and
calls :meth:`PathCheck.check` before it does anything else. The check raises
:class:`firmware_model.errors.InputError` (one line naming the flag and the file,
exit 2 from :mod:`hil.cli`) when:

* an input (``--params``, ``--tables``, a log to replay, ...) is not a readable file;
* an output's suffix is not one its writer knows (:data:`PLOT`: what matplotlib's Agg
  canvas writes; :data:`LOG`: the registry of :mod:`hil.logs.writer`);
* an output is a directory, or is not writable, or its directory is missing or not
  writable (tried: a probe file is created there and removed, since ``os.access``
  says yes to root on /proc and read-only file systems);
* two outputs are the same file, or an output is one of the inputs (by device and
  inode when the file exists, so links and other spellings of a path count too).
  Character devices (``/dev/null``, ``/dev/full``) are accepted as outputs, also
  several times.

Numbers: :func:`number` gives the ``add_argument`` keywords of a flag that refuses a
value that is not finite or out of range while the flags are parsed;
:func:`check_number` is the same check for values that come from code.

Writing: :func:`atomic_path` gives a writer a temporary file beside the output and
moves it into place only when the writer succeeded, so a full disk or an I/O error
leaves the previous file as it was and no partial file behind (character devices are
written directly). :class:`OutputWriter` runs each output's writer, turns an
``OSError`` into one line naming the file and goes on with the next output; its
:meth:`OutputWriter.report` prints the lines and gives exit code 1 if any failed.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import shutil
import stat
import sys
import tempfile
from collections.abc import Callable, Collection, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

from firmware_model.errors import InputError
from hil.process.signals import deferred_signals

PathLike = str | os.PathLike[str]


@dataclass(frozen=True)
class Kind:
    """What an output is, for its suffix check: ``suffixes()`` gives the known ones
    (lower case, with the dot)."""

    what: str
    suffixes: Callable[[], Collection[str]]


def plot_suffixes() -> frozenset[str]:
    """The file types matplotlib's Agg canvas writes (``.pgf`` only with LaTeX on PATH,
    which it needs for its text)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    types = set(FigureCanvasAgg.get_supported_filetypes())
    if shutil.which("latex") is None:
        types.discard("pgf")
    return frozenset(f".{t}" for t in types)


def log_suffixes() -> frozenset[str]:
    """The CAN log formats of :mod:`hil.logs.writer`."""
    from hil.logs.writer import FORMATS

    return frozenset(FORMATS)


PLOT = Kind("plot", plot_suffixes)
LOG = Kind("log", log_suffixes)


def _label(flag: str, path: PathLike) -> str:
    return f"{flag} {os.fspath(path)}" if flag else os.fspath(path)


def _identity(path: Path) -> tuple[int, int] | str:
    """(device, inode) of an existing file, else its resolved path."""
    try:
        st = path.stat()
        return (st.st_dev, st.st_ino)
    except OSError:
        return os.path.realpath(path)


def _is_char_device(path: Path) -> bool:
    try:
        return stat.S_ISCHR(path.stat().st_mode)
    except OSError:
        return False


def _probe_directory(label: str, directory: Path) -> None:
    """InputError unless a file can be created in ``directory`` (created and removed)."""
    if not directory.is_dir():
        what = "is not a directory" if directory.exists() else "does not exist"
        raise InputError(f"{label}: directory {directory} {what}")
    with deferred_signals():  # a signal in between would leave the probe behind
        try:
            fd, probe = tempfile.mkstemp(dir=directory, prefix=".emb-hil-probe-")
        except OSError as err:
            raise InputError(f"{label}: directory {directory} is not writable "
                             f"({err.strerror or err})") from None
        os.close(fd)
        with contextlib.suppress(OSError):
            os.unlink(probe)


class PathCheck:
    """The files of one command: add inputs and outputs, then :meth:`check` them all."""

    def __init__(self) -> None:
        self.inputs: list[tuple[str, Path]] = []
        self.outputs: list[tuple[str, Path, Kind | None, bool]] = []

    def input(self, flag: str, path: PathLike | None) -> PathCheck:
        """A file the command reads (None: not given)."""
        if path is not None:
            self.inputs.append((flag, Path(path)))
        return self

    def output(self, flag: str, path: PathLike | None, kind: Kind | None = None, *,
               make_parents: bool = False) -> PathCheck:
        """A file the command writes (None: not given); ``kind`` checks its suffix;
        ``make_parents``: the writer creates missing directories, so the nearest one
        that exists must be writable instead."""
        if path is not None:
            self.outputs.append((flag, Path(path), kind, make_parents))
        return self

    def check(self) -> None:
        """InputError (one line) for the first problem; see the module docstring."""
        for flag, path in self.inputs:
            _check_input(flag, path)
        seen: dict[tuple[int, int] | str, str] = {}
        for flag, path in self.inputs:
            seen.setdefault(_identity(path), _label(flag, path))
        inputs = dict(seen)
        for flag, path, kind, make_parents in self.outputs:
            label = _label(flag, path)
            _check_output(label, path, kind, make_parents)
            key = _identity(path)
            if key in inputs:
                raise InputError(f"{label}: is the input {inputs[key]} (an output may not "
                                 "overwrite an input)")
            if key in seen and not _is_char_device(path):
                raise InputError(f"{label}: same file as {seen[key]} (every output needs "
                                 "its own file)")
            seen[key] = label


def _check_input(flag: str, path: Path) -> None:
    label = _label(flag, path)
    if not os.fspath(path):
        raise InputError(f"{flag}: empty path")
    if not path.exists():
        raise InputError(f"{label}: no such file")
    if path.is_dir():
        raise InputError(f"{label}: is a directory, not a file")
    if not os.access(path, os.R_OK):
        raise InputError(f"{label}: not readable")


def _check_output(label: str, path: Path, kind: Kind | None, make_parents: bool) -> None:
    if path.is_dir():
        raise InputError(f"{label}: is a directory, not a file")
    if not os.fspath(path) or path.name == "":
        raise InputError(f"{label}: not a file name")
    if kind is not None:  # the name says the format, also of a device (a link named x.asc)
        known = kind.suffixes()
        suffix = path.suffix.lower()
        if suffix not in known:
            raise InputError(f"{label}: unsupported suffix {suffix or '(none)'!r} for a "
                             f"{kind.what} (use {', '.join(sorted(known))})")
    if path.exists() and not path.is_file():  # a device, a pipe: written in place
        if not os.access(path, os.W_OK):
            raise InputError(f"{label}: not writable")
        return
    if path.exists():
        try:
            os.close(os.open(path, os.O_WRONLY))  # no O_TRUNC: the file stays as it is
        except OSError as err:
            raise InputError(f"{label}: not writable ({err.strerror or err})") from None
    directory = path.parent
    if make_parents:
        while not directory.exists() and directory != directory.parent:
            directory = directory.parent
    _probe_directory(label, directory)


def number(lo: float | None = None, hi: float | None = None, *, lo_open: bool = False,
           hi_open: bool = False, integer: bool = False, unit: str = "") -> dict[str, Any]:
    """Keyword arguments of ``parser.add_argument`` for a finite number in [lo, hi]
    (``lo_open``/``hi_open``: the bound itself excluded; ``integer``: an int): a value
    out of range raises InputError while the flags are parsed, before any work, as
    ``--flag VALUE: must be ...`` (what :func:`check_number` says)."""

    class CheckedNumber(argparse.Action):
        def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace,
                     values: Any, option_string: str | None = None) -> None:
            check_number(option_string or self.dest, values, lo, hi, lo_open=lo_open,
                         hi_open=hi_open, unit=unit)
            setattr(namespace, self.dest, values)

    return {"type": int if integer else float, "action": CheckedNumber}


def _range_problem(value: float, lo: float | None, hi: float | None, lo_open: bool,
                   hi_open: bool, unit: str) -> str | None:
    if not math.isfinite(value):
        return "must be a finite number"
    low_bad = lo is not None and (value <= lo if lo_open else value < lo)
    high_bad = hi is not None and (value >= hi if hi_open else value > hi)
    if not (low_bad or high_bad):
        return None
    u = f" {unit}" if unit else ""
    if lo is not None and hi is not None:
        return (f"must be in {'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"
                f"{u}")
    if lo is not None:
        return f"must be {'>' if lo_open else '>='} {lo:g}{u}"
    return f"must be {'<' if hi_open else '<='} {hi:g}{u}"


def check_number(flag: str, value: float, lo: float | None = None, hi: float | None = None,
                 *, lo_open: bool = False, hi_open: bool = False, unit: str = "") -> None:
    """InputError (one line naming ``flag``) unless ``value`` is finite and in range."""
    problem = _range_problem(value, lo, hi, lo_open, hi_open, unit)
    if problem:
        raise InputError(f"{flag} {value!r}: {problem}")


@contextlib.contextmanager
def atomic_path(path: PathLike) -> Iterator[Path]:
    """A path to write ``path`` through: a temporary file beside it (same suffix, so
    writers that go by suffix still work), moved over ``path`` (the file a link points
    to) when the block ends without an exception and removed otherwise; a device or a
    pipe is yielded as is."""
    if Path(path).exists() and not Path(path).is_file():
        yield Path(path)
        return
    target = Path(os.path.realpath(path))  # a link: its file is replaced, not the link
    tmp: Path | None = None
    try:
        with deferred_signals():  # the file and its name for the clean-up, together
            fd, tmp_name = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.",
                                            suffix=target.suffix)
            os.close(fd)
            tmp = Path(tmp_name)
        yield tmp
        try:
            mode = stat.S_IMODE(target.stat().st_mode)
        except OSError:
            umask = os.umask(0)
            os.umask(umask)
            mode = 0o666 & ~umask
        os.chmod(tmp, mode)
        os.replace(tmp, target)
    finally:
        if tmp is not None:
            with contextlib.suppress(OSError):
                tmp.unlink()


def write_text(path: PathLike, text: str, sync: bool = True) -> None:
    """Write ``text`` (UTF-8) to ``path`` through :func:`atomic_path`; ``sync``: on disk
    before it replaces the previous file (a file system that reports a full disk only
    when the data is written back reports it here)."""
    with atomic_path(path) as tmp, open(tmp, "w", encoding="utf-8") as f:
        f.write(text)
        f.flush()
        if sync and tmp.is_file():
            os.fsync(f.fileno())


class OutputWriter:
    """Writes a command's outputs one by one; a failed one is a line, not the end."""

    def __init__(self, prog: str = "emb-hil") -> None:
        self.prog = prog
        self.failures: list[str] = []

    def add_failure(self, line: str) -> None:
        """Record a failure found elsewhere (e.g. a CAN log that hit a full disk)."""
        self.failures.append(line)

    @contextlib.contextmanager
    def writing(self, flag: str, path: PathLike) -> Iterator[None]:
        """Run the block that writes ``path``; an OSError becomes a failure line."""
        try:
            yield
        except OSError as err:
            self.failures.append(f"{_label(flag, path)}: cannot write "
                                 f"({err.strerror or err})")

    def text(self, flag: str, path: PathLike | None, text: str) -> bool:
        """Write a text output atomically (``path`` None: not asked for); False if it
        failed."""
        if path is None:
            return False
        return self.file(flag, path, lambda tmp: write_text(tmp, text))

    def file(self, flag: str, path: PathLike | None, write: Callable[[Path], object]) -> bool:
        """``write(tmp)`` writes the output, through :func:`atomic_path` (``path`` None:
        not asked for); False if it failed."""
        if path is None:
            return False
        failed = len(self.failures)
        with self.writing(flag, path), atomic_path(path) as tmp:
            write(tmp)
        return len(self.failures) == failed

    def report(self, stream: TextIO | None = None) -> int:
        """Print one line per failure; 1 if any failed, else 0."""
        out = sys.stderr if stream is None else stream
        for line in self.failures:
            print(f"{self.prog}: error: {line}", file=out)
        return 1 if self.failures else 0
