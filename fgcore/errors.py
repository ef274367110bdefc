"""The one exception type users see.

Every bad input (a file, a key, a value) is reported as a ``FuncGraspError`` whose message is
one line naming the file or key and what is wrong. The CLI prints it and exits non-zero.
"""

from __future__ import annotations


class FuncGraspError(Exception):
    """A user-facing error: one line, names the file or key and what is wrong."""

    def __init__(self, message: str) -> None:
        super().__init__(" ".join(str(message).split()))


class ConfigError(FuncGraspError):
    """A params.yaml key is unknown, missing or has a bad value."""


class ArtifactError(FuncGraspError):
    """An artifact file is missing, unreadable or has the wrong schema."""
