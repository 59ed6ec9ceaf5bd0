"""Runs a benchmark script inside `blender -b` and collects the figures it writes: the
benchmarks whose measurement must include Blender (operators, Cycles) run themselves this
way (`./run bench` skips this helper, whose name starts with _)."""
import argparse
import json
import os
import subprocess
import sys
import tempfile


def bench_main(script, doc, inside, summarise, reps):
    """The command line of a benchmark that measures inside Blender: run by hand it starts
    Blender on `script`, which runs `inside(args)` there (args.out: where to write its JSON,
    args.reps); back outside, `summarise(figures)` prints them."""
    p = argparse.ArgumentParser(description=doc.splitlines()[0])
    p.add_argument("--out", required=True, help="JSON file for the figures")
    p.add_argument("--reps", type=int, default=reps)
    p.add_argument("--blender", default=os.environ.get("BLENDER", "blender"))
    p.add_argument("--inside", action="store_true", help=argparse.SUPPRESS)
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]
    args = p.parse_args(argv)
    if args.inside:
        inside(args)
        sys.stdout.flush()
        os._exit(0)
    summarise(run_inside(script, args.blender, ["--reps", str(args.reps)], args.out))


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
