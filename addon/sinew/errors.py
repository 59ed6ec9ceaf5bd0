"""Sinew's one exception hierarchy, so a caller catches ``SinewError`` and has them all.

- ``SinewError``: the root; every error the native core raises is one.
- ``FileError(SinewError, OSError)``: a file that cannot be read or written; names the file.
- ``SpecError(SinewError, ValueError)``: a malformed field of a session or spec; ``field``
  names where.
- ``SessionError(SpecError)``: a session file that cannot be run.
- ``CollisionError(SinewError)``: a muscle that leaves its allowed regions; carries what the
  check found, so a front end can show where and offer the fixes.
"""

from ._native import FileError, SinewError

__all__ = ["REPORTED", "CollisionError", "FileError", "SessionError", "SinewError", "SpecError"]


class SpecError(SinewError, ValueError):
    """A malformed part of a session or transfer-function spec; `field` names where."""

    def __init__(self, field, problem):
        super().__init__(f"{field}: {problem}")
        self.field, self.problem = field, problem


class SessionError(SpecError):
    """A session file that cannot be run; the message names the file or the bad field."""


class CollisionError(SinewError):
    """A muscle that leaves its allowed regions: ``spec`` (the MuscleSpec checked) and
    ``check`` (its PenetrationResult: colliding stations, hit points, safe half-widths)."""

    def __init__(self, message, spec, check):
        super().__init__(message)
        self.spec, self.check = spec, check


# What a front end (the command line, the batch entry, an operator) tells the user as a
# message rather than a traceback: Sinew's errors, the system's (a file, the disk) and the
# bad values numpy and the native bindings refuse.
REPORTED = (SinewError, OSError, ValueError)
