"""The one exception type users see.

Every bad input (a file, a key, a value) is reported as a ``FuncGraspError`` whose message is
one line naming the file or key and what is wrong. The CLI prints it and exits non-zero.
"""

from __future__ import annotations

import errno


class FuncGraspError(Exception):
    """A user-facing error: one line, names the file or key and what is wrong."""

    def __init__(self, message: str) -> None:
        super().__init__(" ".join(str(message).split()))


class ConfigError(FuncGraspError):
    """A params.yaml key is unknown, missing or has a bad value."""


class ArtifactError(FuncGraspError):
    """An artifact file is missing, unreadable or has the wrong schema."""


def os_error_line(exc: OSError) -> str:
    """One line for an ``OSError``: the file it names (if any) and the reason (``strerror``)."""
    why = exc.strerror or type(exc).__name__
    if exc.errno == errno.ENOSPC:
        why = "no space left on device (nothing partial is kept; free space and rerun)"
    line = why if exc.filename is None else f"{exc.filename}: {why}"
    return " ".join(line.split())
