"""Session fields turned into arrays, with a SpecError naming the field when they are not
what the session format says (shared by the classification and modeling stages)."""

import numpy as np

from .errors import SpecError


def vec3(value, field):
    """Three finite numbers as a float array."""
    try:
        v = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        v = None
    if v is None or v.shape != (3,) or not np.all(np.isfinite(v)):
        raise SpecError(field, f"must be three finite numbers, got {value!r}")
    return v


def points(value, field, dim=3):
    """A list of points of `dim` coordinates as an (n, dim) float array."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        arr = None
    if arr is None or arr.ndim != 2 or arr.shape[1] != dim:
        raise SpecError(field, f"must be a list of [{', '.join('xyz'[:dim])}] points")
    return arr
