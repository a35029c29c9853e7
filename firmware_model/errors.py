"""The one exception type for bad input, shared by every package.

Anything a user hands the tool (a parameter, design, DBC or log file, a frame, a
flag value) that is wrong raises :class:`InputError` with a one-line message that
names the input and what is wrong. The command line turns it into
``emb-hil: error: <message>`` and exit code 2, never a traceback.
"""

from __future__ import annotations


class InputError(ValueError):
    """Bad user input. ``str(err)`` is one line: '<input>: <what is wrong>'."""

    def __init__(self, message: str) -> None:
        super().__init__(" ".join(str(message).split()))
