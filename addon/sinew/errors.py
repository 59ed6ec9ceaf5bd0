"""Sinew's one exception hierarchy, so a caller catches ``SinewError`` and has them all.

- ``SinewError``: the root; every error the native core raises is one.
- ``FileError(SinewError, OSError)``: a file that cannot be read or written; names the file.
- ``SpecError(SinewError, ValueError)``: a malformed field of a session or spec; ``field``
  names where.
- ``SessionError(SpecError)``: a session file that cannot be run.
"""

from ._native import FileError, SinewError

__all__ = ["REPORTED", "FileError", "SessionError", "SinewError", "SpecError"]


class SpecError(SinewError, ValueError):
    """A malformed part of a session or transfer-function spec; `field` names where."""

    def __init__(self, field, problem):
        super().__init__(f"{field}: {problem}")
        self.field, self.problem = field, problem


class SessionError(SpecError):
    """A session file that cannot be run; the message names the file or the bad field."""


# What a front end (the command line, the batch entry, an operator) tells the user as a
# message rather than a traceback: Sinew's errors, the system's (a file, the disk) and the
# bad values numpy and the native bindings refuse.
REPORTED = (SinewError, OSError, ValueError)
