"""Transfer functions from their session-file form (a preset name or window + stops)."""

from ._native import TransferFunction
from .errors import SpecError
from .presets import PRESETS


def resolve_spec(spec, field="transfer_function"):
    """The explicit {window, interpolation, stops} form of a preset name or spec dict."""
    if isinstance(spec, str):
        spec = {"preset": spec}
    if not isinstance(spec, dict):
        raise SpecError(field, "must be a preset name or an object")
    if "preset" in spec:
        name = spec["preset"]
        if not isinstance(name, str) or name not in PRESETS:
            raise SpecError(f"{field}.preset", f"unknown preset {name!r} (known: {', '.join(sorted(PRESETS))})")
        base = PRESETS[name]
        return {"window": list(base["window"]), "interpolation": base["interpolation"],
                "stops": [list(s) for s in base["stops"]], "preset": name}
    window = spec.get("window")
    if (not isinstance(window, (list, tuple)) or len(window) != 2
            or not all(isinstance(w, (int, float)) for w in window) or not window[1] > window[0]):
        raise SpecError(f"{field}.window", "must be [low, high] numbers with high > low")
    interpolation = spec.get("interpolation", "LINEAR")
    if interpolation not in ("LINEAR", "CONSTANT"):
        raise SpecError(f"{field}.interpolation", "must be 'LINEAR' or 'CONSTANT'")
    stops = spec.get("stops")
    if not isinstance(stops, list) or not stops:
        raise SpecError(f"{field}.stops", "must be a non-empty list of [t, r, g, b, a]")
    for i, s in enumerate(stops):
        if (not isinstance(s, (list, tuple)) or len(s) != 5
                or not all(isinstance(x, (int, float)) for x in s)):
            raise SpecError(f"{field}.stops[{i}]", "must be [t, r, g, b, a] numbers")
        if not all(0.0 <= x <= 1.0 for x in s):
            raise SpecError(f"{field}.stops[{i}]", "values must lie in [0, 1]")
    return {"window": [float(w) for w in window], "interpolation": interpolation,
            "stops": [[float(x) for x in s] for s in stops]}


def transfer_function(spec, field="transfer_function"):
    """The native TransferFunction of a session spec."""
    s = resolve_spec(spec, field)
    return TransferFunction(s["window"][0], s["window"][1], [tuple(x) for x in s["stops"]],
                            s["interpolation"])
