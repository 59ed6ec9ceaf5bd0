"""Runs a benchmark script inside `blender -b` and collects the figures it writes: the
benchmarks whose measurement must include Blender (operators, Cycles) run themselves this
way (`./run bench` skips this helper, whose name starts with _)."""
import json
import os
import subprocess
import sys
import tempfile


def run_inside(script, blender, args, out):
    """Runs `script --inside --out TMP ARGS` in Blender, writes its JSON to `out` atomically
    and returns it; exits with Blender's output when it failed."""
    out = os.path.abspath(out)
    os.makedirs(os.path.dirname(out), exist_ok=True)
    fd, tmp = tempfile.mkstemp(suffix=".json", dir=os.path.dirname(out))
    os.close(fd)
    try:
        cmd = [blender, "-b", "--factory-startup", "-noaudio", "--python-exit-code", "1",
               "-P", os.path.abspath(script), "--", "--inside", "--out", tmp, *args]
        run = subprocess.run(cmd, capture_output=True, text=True)
        if run.returncode != 0 or os.path.getsize(tmp) == 0:
            sys.stderr.write(run.stdout[-4000:] + run.stderr[-4000:])
            sys.exit(f"{os.path.basename(script)}: Blender failed (exit {run.returncode})")
        with open(tmp) as f:
            res = json.load(f)
        with open(tmp, "w") as f:
            json.dump(res, f, indent=2)
        os.replace(tmp, out)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return res
