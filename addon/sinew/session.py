"""The session file (DESIGN section 9): one JSON document that a batch run, a test and an
interactive session share. `run_session` executes its headless stages in order."""

import json
import os
import time

from . import io
from .classification import classify_session
from .modeling import model_session_muscles
from .errors import SessionError
from .transfer import resolve_spec, transfer_function

SCHEMA_VERSION = 1


def load_session(path):
    """Parses and checks a session file; returns (session dict, folder for relative paths)."""
    try:
        with open(path) as f:
            session = json.load(f)
    except FileNotFoundError:
        raise SessionError(path, "session file not found") from None
    except json.JSONDecodeError as e:
        raise SessionError(path, f"not valid JSON ({e})") from None
    check_session(session)
    return session, os.path.dirname(os.path.abspath(path))


def check_session(session):
    if not isinstance(session, dict):
        raise SessionError("session", "must be a JSON object")
    version = session.get("sinew_session")
    if version != SCHEMA_VERSION:
        raise SessionError("sinew_session", f"must be {SCHEMA_VERSION}, got {version!r}")
    if "volume" not in session:
        raise SessionError("volume", "is required")
    resolve_spec(session.get("transfer_function", "ct_muscle"))
    output = session.get("output", {})
    if not isinstance(output, dict):
        raise SessionError("output", "must be an object")
    if "dir" in output and not isinstance(output["dir"], str):
        raise SessionError("output.dir", "must be a folder path")
    render = output.get("render", {})
    if not isinstance(render, dict):
        raise SessionError("output.render", "must be an object")
    size = render.get("size", [800, 800])
    if not (isinstance(size, list) and len(size) == 2 and all(isinstance(s, int) and 0 < s <= 16384 for s in size)):
        raise SessionError("output.render.size", "must be [width, height] in pixels")
    samples = render.get("samples", 32)
    if not (isinstance(samples, int) and samples > 0):
        raise SessionError("output.render.samples", "must be a positive whole number")


def output_dir(session, base_dir, override=None):
    return override or io.resolve_path(session.get("output", {}).get("dir", "out"), base_dir)


def run_session(session, base_dir, out_dir=None, log=print):
    """Runs the headless stages: load the volume and write ct.vdb; classify when the session
    has marks (labels.vdb); model its muscles (muscles.vdb, fibers.json); report.json.

    Returns (report, CT volume, transfer-function spec, label volume or None) so a caller
    (the Blender batch entry) can go on to render without recomputing anything."""
    check_session(session)
    out = output_dir(session, base_dir, out_dir)
    os.makedirs(out, exist_ok=True)
    report = {"sinew_session": SCHEMA_VERSION, "timings_s": {}, "outputs": {}}

    t = time.perf_counter()
    volume = io.load_volume(session["volume"], base_dir)
    report["timings_s"]["load_volume"] = time.perf_counter() - t
    tf_spec = resolve_spec(session.get("transfer_function", "ct_muscle"))
    transfer_function(tf_spec)  # the native side accepts it
    lo, hi = volume.value_range
    report["volume"] = {"source": volume.source, "dims": list(volume.dims),
                        "spacing": list(volume.spacing), "origin": list(volume.origin),
                        "value_range": [lo, hi], "units": volume.units,
                        "original_type": volume.original_type}
    log(f"sinew: loaded {volume.source} {volume.dims} in {report['timings_s']['load_volume']:.2f} s")

    t = time.perf_counter()
    ct_path = os.path.join(out, "ct.vdb")
    io.write_ct_vdb(volume, ct_path)
    report["timings_s"]["write_ct_vdb"] = time.perf_counter() - t
    report["outputs"]["ct"] = ct_path
    log(f"sinew: wrote {ct_path}")

    labels = None
    if session.get("marks"):
        labels, creport = classify_session(session, volume, transfer_function(tf_spec), out_dir=out,
                                           resolve_tf=transfer_function)
        report["classification"] = creport
        report["timings_s"]["classification"] = creport["timings_s"]["total"]
        report["outputs"]["labels"] = creport["labels_path"]
        counts = ", ".join(f"{n} {r['voxels']}" for n, r in creport["regions"].items())
        log(f"sinew: classified in {creport['timings_s']['total']:.2f} s: {counts} voxels")

    if session.get("muscles"):
        mreport = model_session_muscles(session, volume, labels, base_dir, out)
        report["muscles"] = mreport
        report["timings_s"]["muscles"] = sum(mreport["timings_s"].values())
        report["outputs"].update({f"muscles_{k}": v for k, v in mreport["files"].items()})
        log(f"sinew: modeled {len(mreport['muscles'])} muscles into {mreport['files'].get('vdb')}")

    io.write_json(os.path.join(out, "report.json"), report)
    return report, volume, tf_spec, labels
