"""The exceptions of prtbake: one class per CLI error kind, with the CLI's message and exit code.

``BakeError`` is the base of all; each kind also derives from the built-in exception a Python
user catches for it (``ValueError`` for bad settings and invalid data, ``FileNotFoundError`` for a
missing file, ``OSError`` for an output that cannot be written). ``exit_code`` is the code
``prtbake`` exits with for the same error (docs/reliability.md), ``file`` the file concerned.
"""

from __future__ import annotations

from typing import Optional


class BakeError(Exception):
    """An error of prtbake: ``str(e)`` is the CLI's message, ``e.exit_code`` its exit code, and
    ``e.file`` the file it concerns (or None)."""

    exit_code: int = 1
    file: Optional[str] = None

    def __str__(self) -> str:
        # The CLI's message as is (OSError's "[Errno ...]" form would hide it).
        return str(self.args[0]) if self.args else ""


class InternalError(BakeError):
    """A bug (exit code 1): please report."""

    exit_code = 1


class UsageError(BakeError, ValueError):
    """A bad setting (exit code 2): an unknown name, a value out of range, a conflict."""

    exit_code = 2


class InputError(BakeError):
    """An input file is unreadable, truncated or corrupt (exit code 3)."""

    exit_code = 3


class MissingFileError(InputError, FileNotFoundError):
    """An input file does not exist (exit code 3)."""


class DataError(BakeError, ValueError):
    """An input was read but its data is invalid, e.g. NaN points (exit code 4)."""

    exit_code = 4


class OutputError(BakeError, OSError):
    """An output could not be written; nothing partial is left (exit code 5)."""

    exit_code = 5


_KINDS = {
    c.__name__: c
    for c in (InternalError, UsageError, InputError, MissingFileError, DataError, OutputError)
}


def make(kind: str, message: str, code: int, file: Optional[str]) -> BakeError:
    """The exception the extension raises for a CLI error of ``kind`` (a class name here)."""
    cls = _KINDS.get(kind, InternalError)
    e = cls(message)
    e.exit_code = code
    e.file = file
    if isinstance(e, OSError):
        e.filename = file
    return e
