"""Session fields checked and converted, with a SpecError naming the field when they are not
what the session format says (docs/session.md). Every stage and the session schema use these,
so a bad value is refused with the same words wherever it stands."""

import difflib
import math

import numpy as np

from .errors import SpecError


def _is_number(value):
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def number(value, field, lo=-math.inf, hi=math.inf):
    """A finite number within [lo, hi], as a float."""
    if not _is_number(value) or not math.isfinite(value):
        raise SpecError(field, f"must be a finite number, got {value!r}")
    if not lo <= value <= hi:
        raise SpecError(field, f"must lie in [{lo:g}, {hi:g}], got {value!r}")
    return float(value)


def integer(value, field, lo=-2**63, hi=2**63 - 1):
    """A whole number within [lo, hi] (2.0 is 2; 2.7 is refused, never rounded)."""
    if not _is_number(value) or not math.isfinite(value) or value != math.floor(value):
        raise SpecError(field, f"must be a whole number, got {value!r}")
    if not lo <= value <= hi:
        raise SpecError(field, f"must lie in [{lo}, {hi}], got {value!r}")
    return int(value)


def boolean(value, field):
    if not isinstance(value, bool):
        raise SpecError(field, f"must be true or false, got {value!r}")
    return value


def string(value, field, choices=None):
    """A string; with `choices`, one of them."""
    if not isinstance(value, str):
        raise SpecError(field, f"must be a string, got {value!r}")
    if choices is not None and value not in choices:
        raise SpecError(field, f"must be one of {', '.join(repr(c) for c in choices)}, got {value!r}")
    return value


def mapping(value, field, known=None):
    """A JSON object; with `known`, a key outside it is refused (a misspelt key would be
    ignored silently otherwise) with the nearest known key suggested."""
    if not isinstance(value, dict):
        raise SpecError(field, f"must be an object, got {type(value).__name__}")
    if known is not None:
        for key in value:
            if key not in known:
                near = difflib.get_close_matches(str(key), sorted(known), n=1)
                hint = f" (did you mean '{near[0]}'?)" if near else f" (known: {', '.join(sorted(known))})"
                raise SpecError(f"{field}.{key}" if field else str(key), f"unknown key{hint}")
    return value


def sequence(value, field, length=None):
    """A JSON list (of `length` items when given)."""
    if not isinstance(value, list) or (length is not None and len(value) != length):
        raise SpecError(field, f"must be a list{f' of {length} items' if length else ''}, got {value!r}")
    return value


def vec3(value, field):
    """Three finite numbers as a float array."""
    if not isinstance(value, (list, tuple, np.ndarray)) or len(value) != 3 or not all(
            _is_number(v) or isinstance(v, np.floating) for v in value):
        raise SpecError(field, f"must be three finite numbers, got {value!r}")
    v = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(v)):
        raise SpecError(field, f"must be three finite numbers, got {value!r}")
    return v


def points(value, field, dim=3):
    """A list of points of `dim` finite coordinates as an (n, dim) float array."""
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError):  # ragged lists
        arr = None
    if (arr is None or arr.dtype.kind not in "iuf" or arr.ndim != 2 or arr.shape[1] != dim
            or not np.all(np.isfinite(arr))):
        raise SpecError(field, f"must be a list of [{', '.join('xyz'[:dim])}] points of finite numbers")
    return arr.astype(float)
