#!/usr/bin/env python3
"""Mutation fuzzer of the session parser (docs/reliability.md): `sinew.session.load_session`
and `check_session`, in-process, against the package staged in the build (SINEW_ADDON_DIR).

Each input is a valid session (data/demo/*.json and the seeds below) with 1 to 4 structural
mutations: a value replaced by another type, a huge, negative or non-finite number, a string,
a deep nesting; a key removed, misspelt or added; list items dropped, repeated or swapped in
from elsewhere. Half the inputs go to `check_session` as Python objects; the other half are
written as a file (JSON with NaN/Infinity, sometimes re-encoded as Latin-1, truncated or with
bytes flipped) and read by `load_session`. A `sinew.SinewError` is the expected answer; any
other exception, or one input taking longer than --timeout seconds, is a finding: it is saved
under --findings (default BUILD/fuzz-findings/session) with its traceback, and the run exits 1.

    SINEW_ADDON_DIR=build/addon python3 tests/fuzz/fuzz_session.py [--seconds 30] [--seed 1]
    python3 tests/fuzz/fuzz_session.py --reproduce FILE   # one saved input, traceback shown
"""
import argparse
import glob
import hashlib
import json
import math
import os
import random
import signal
import sys
import tempfile
import time
import traceback

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
ADDON_DIR = os.environ.get("SINEW_ADDON_DIR") or os.path.join(ROOT, "build", "addon")
sys.path.insert(0, ADDON_DIR)
import sinew  # noqa: E402
import sinew.session  # noqa: E402

SINEW_ERROR = sinew.SinewError

# Small sessions that pass check_session, besides the demo's.
EXTRA_SEEDS = [
    {"sinew_session": 1, "volume": {"path": "ct.nrrd"}},
    {"sinew_session": 1, "volume": {"path": "ct.raw", "raw": {"dims": [16, 16, 16], "type": "int16",
                                                              "spacing": [1, 1, 1], "big_endian": False}},
     "transfer_function": "ct_bone", "output": {"dir": "out", "render": {"size": [64, 48], "samples": 4}}},
    {"sinew_session": 1, "volume": "ct.nii.gz",
     "transfer_function": {"window": [-1000, 400], "interpolation": "CONSTANT",
                           "stops": [[0, 0, 0, 0, 0], [0.5, 1, 0.5, 0.5, 0.1], [1, 1, 1, 1, 0.5]]},
     "regions": [{"id": 1, "name": "muscle", "color": [0.8, 0.2, 0.1]}, {"id": 2, "name": "bone"}],
     "marks": [{"region": 1, "ray": {"space": "index", "origin": [8, -5, 8], "direction": [0, 1, 0]},
                "transfer_function": "ct_muscle", "brush_radius_px": 3}]},
]

INTERESTING = [None, True, False, 0, 1, -1, 2, 2.7, -0.0, 1e-300, 2 ** 31, 2 ** 31 - 1, -2 ** 31, 2 ** 63,
               2 ** 64, -2 ** 63, 10 ** 30, 1e308, float("inf"), float("-inf"), float("nan"), "", "0", "1",
               "many", "x" * 5000, "nan", "inf", "1e999", "é", "\u0000", "\ud800", "../../etc/passwd", "/dev/zero",
               "%s%n%d", [], {}, [0], [1, 2], [1, 2, 3], [[]], [None], {"": None}, {"a": 1}]


def deep(n):
    v = []
    for _ in range(n):
        v = [v]
    return v


def clone(obj):
    """A copy of a JSON tree without recursion: mutations nest lists hundreds deep, deeper than
    copy.deepcopy's recursion goes."""
    if not isinstance(obj, (dict, list)):
        return obj
    top = type(obj)()
    stack = [(obj, top)]
    while stack:
        src, dst = stack.pop()
        for k, v in (src.items() if isinstance(src, dict) else enumerate(src)):
            c = type(v)() if isinstance(v, (dict, list)) else v
            if c is not v:
                stack.append((v, c))
            if isinstance(dst, dict):
                dst[k] = c
            else:
                dst.append(c)
    return top


def pick(rng, obj):
    """A random (path, value) of a JSON tree by a random walk from the root, which stops at
    each level with probability 0.3 (cheap on big sessions and deep nestings)."""
    path = ()
    while isinstance(obj, (dict, list)) and obj and rng.random() > 0.3:
        k = rng.choice(list(obj)) if isinstance(obj, dict) else rng.randrange(len(obj))
        path += (k,)
        obj = obj[k]
    return path, obj


def walk(obj):
    """Every value of a JSON tree, iteratively."""
    stack = [obj]
    while stack:
        v = stack.pop()
        yield v
        if isinstance(v, dict):
            stack.extend(v.values())
        elif isinstance(v, list):
            stack.extend(v)


def get(obj, path):
    for p in path:
        obj = obj[p]
    return obj


def all_keys(seeds):
    return sorted({k for s in seeds for v in walk(s) if isinstance(v, dict) for k in v})


class Mutator:
    def __init__(self, rng, seeds):
        self.rng = rng
        self.seeds = seeds
        self.keys = all_keys(seeds)

    def value(self, like=None):
        r = self.rng
        c = r.random()
        if c < 0.45:
            return clone(r.choice(INTERESTING))
        if c < 0.55:  # json.load gives at most ~1000 levels under Python's default limit
            return deep(r.choice([2, 10, 100, 500]))
        if c < 0.65 and like is not None:  # the same value with its type changed
            if isinstance(like, bool):
                return int(like) if r.random() < 0.5 else str(like).lower()
            if isinstance(like, (int, float)):
                return r.choice([str(like), [like], float(like) + 0.5, -like, like * 10 ** r.randint(3, 30),
                                 {"value": like}])
            if isinstance(like, str):
                return r.choice([[like], len(like), like.encode("utf-8", "surrogatepass").decode("latin-1"),
                                 like + "\x00", like.upper(), like * 3, {"path": like}])
            if isinstance(like, list):
                return r.choice([like[:1], like * 2, {str(i): v for i, v in enumerate(like)},
                                 len(like), [like]])
            if isinstance(like, dict):
                return r.choice([list(like.values()), list(like.keys()), [like], json.dumps(like)])
        if c < 0.8:  # a part of a seed, spliced in
            seed = r.choice(self.seeds)
            return clone(pick(r, seed)[1])
        return r.choice([r.randint(-10, 10), r.uniform(-1e6, 1e6), r.getrandbits(r.choice([8, 32, 64, 128])),
                         "".join(chr(r.randint(1, 0x2FF)) for _ in range(r.randint(0, 12)))])

    def key(self):
        r = self.rng
        k = r.choice(self.keys)
        return r.choice([k, k[:-1], k + "s", k.upper(), " " + k, k.replace("_", "-"), "", "__proto__",
                         "x" * 300, "é" + k])

    def mutate(self, session):
        r = self.rng
        for _ in range(r.randint(1, 4)):
            path, node = pick(r, session)
            c = r.random()
            if not path:  # the root itself
                if c < 0.05:
                    return self.value(session)
                if not isinstance(session, dict):
                    continue
                path, node = (), session
                c = 0.6 + 0.4 * c
            parent = get(session, path[:-1]) if path else None
            last = path[-1] if path else None
            if c < 0.45 and parent is not None:
                parent[last] = self.value(node)
            elif c < 0.6 and parent is not None:
                if isinstance(parent, dict):
                    del parent[last]
                elif parent:
                    parent.pop(last)
            elif isinstance(node, dict):
                op = r.random()
                if op < 0.5:
                    node[self.key()] = self.value()
                elif node:  # a key renamed
                    k = r.choice(list(node))
                    node[self.key() if r.random() < 0.5 else k[:-1]] = node.pop(k)
            elif isinstance(node, list):
                op = r.random()
                if op < 0.3 or not node:
                    node.append(self.value(node[0] if node else None))
                elif op < 0.5:
                    node.insert(r.randrange(len(node) + 1), clone(r.choice(node)))
                elif op < 0.7:
                    del node[r.randrange(len(node))]
                elif op < 0.8:
                    node *= r.choice([0, 2, 50])
                else:
                    r.shuffle(node)
            elif parent is not None:
                parent[last] = self.value(node)
        return session

    def mutate_bytes(self, data):
        r = self.rng
        c = r.random()
        if c < 0.05:  # nesting deeper than json.load's recursion allows
            n = r.choice([1000, 5000, 100000])
            return b"[" * n + data + b"]" * n
        if c < 0.3:
            return data[: r.randrange(len(data) + 1)]
        if c < 0.5:
            text = data.decode("utf-8", "surrogatepass")
            try:
                return text.encode("latin-1")
            except UnicodeEncodeError:
                return data + b"\xff"
        b = bytearray(data)
        for _ in range(r.randint(1, 8)):
            op = r.random()
            i = r.randrange(len(b) + 1)
            if op < 0.4:
                b[i:i] = bytes([r.choice([0, 0x80, 0xC3, 0xE9, 0xFF, 0xFE, ord("{"), ord("["), ord('"'),
                                          ord(","), ord("\\")])])
            elif op < 0.7 and i < len(b):
                b[i] = r.randrange(256)
            elif i < len(b):
                del b[i:i + r.randint(1, 16)]
        if r.random() < 0.1:
            b = bytearray(b"\xef\xbb\xbf") + b  # a BOM
        return bytes(b)


class Timeout(Exception):
    pass


def on_alarm(signum, frame):
    raise Timeout("one input ran past the time limit")


def run_one(kind, payload, tmp, timeout=0):
    """Runs one input; returns None or the exception that is a finding."""
    try:
        signal.alarm(timeout)
        if kind == "object":
            sinew.session.check_session(payload)
        else:
            path = os.path.join(tmp, "session.json")
            with open(path, "wb") as f:
                f.write(payload)
            sinew.session.load_session(path)
    except SINEW_ERROR:
        return None
    except Timeout as e:
        return e
    except Exception as e:  # noqa: BLE001  (the finding; RecursionError and MemoryError included)
        return e
    finally:
        signal.alarm(0)
    return None


def signature(exc):
    tb = traceback.extract_tb(exc.__traceback__)
    frame = tb[-1] if tb else None
    where = f"{os.path.basename(frame.filename)}:{frame.lineno}" if frame else "?"
    return f"{type(exc).__name__} at {where}"


def payload_bytes(kind, payload):
    return payload if kind == "file" else json.dumps(payload, allow_nan=True).encode("utf-8", "surrogatepass")


def load_seeds():
    seeds = []
    for path in sorted(glob.glob(os.path.join(ROOT, "data", "demo", "*session*.json"))):
        with open(path) as f:
            seeds.append(json.load(f))
    seeds += clone(EXTRA_SEEDS)
    kept = []
    for s in seeds:
        try:  # a seed the parser refuses tests less: said, and left out
            sinew.session.check_session(s)
            kept.append(s)
        except SINEW_ERROR as e:
            print(f"fuzz_session: seed left out, the parser refuses it: {e}")
    if not kept:
        sys.exit("fuzz_session: the parser refuses every seed")
    return kept


def reproduce(path):
    data = open(path, "rb").read()
    kind = "object" if path.endswith(".object.json") else "file"
    if kind == "object":
        limit = sys.getrecursionlimit()
        sys.setrecursionlimit(10000)  # the object was made in Python, not by json.load
        payload = json.loads(data)
        sys.setrecursionlimit(limit)
    else:
        payload = data
    with tempfile.TemporaryDirectory() as tmp:
        exc = run_one(kind, payload, tmp)
    if exc is None:
        print(f"fuzz_session: {path}: no finding (a SinewError or accepted)")
        return 0
    traceback.print_exception(type(exc), exc, exc.__traceback__)
    return 1


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=30)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--timeout", type=int, default=10, help="seconds one input may take")
    ap.add_argument("--findings", default=os.path.join(os.environ.get("SINEW_BUILD", os.path.join(ROOT, "build")),
                                                       "fuzz-findings", "session"))
    ap.add_argument("--reproduce", metavar="FILE")
    args = ap.parse_args()
    signal.signal(signal.SIGALRM, on_alarm)
    if args.reproduce:
        return reproduce(args.reproduce)

    rng = random.Random(args.seed)
    seeds = load_seeds()
    mut = Mutator(rng, seeds)
    found = {}
    execs = 0
    start = time.monotonic()
    shm = "/dev/shm" if os.path.isdir("/dev/shm") and os.access("/dev/shm", os.W_OK) else None
    with tempfile.TemporaryDirectory(dir=shm) as tmp:
        while time.monotonic() - start < args.seconds:
            session = mut.mutate(clone(rng.choice(seeds)))
            if rng.random() < 0.5:
                kind, payload = "object", session
            else:
                try:
                    data = json.dumps(session, allow_nan=True, ensure_ascii=rng.random() < 0.5).encode(
                        "utf-8", "surrogatepass")
                except RecursionError:  # mutations nested it deeper than json.dumps goes
                    continue
                kind, payload = "file", (mut.mutate_bytes(data) if rng.random() < 0.4 else data)
            exc = run_one(kind, payload, tmp, args.timeout)
            execs += 1
            if exc is None:
                continue
            sig = signature(exc)
            if sig in found:
                continue
            os.makedirs(args.findings, exist_ok=True)
            data = payload_bytes(kind, payload)
            name = hashlib.sha1(data).hexdigest()[:12] + (".object.json" if kind == "object" else ".json")
            repro = os.path.join(args.findings, name)
            with open(repro, "wb") as f:
                f.write(data)
            with open(repro + ".txt", "w") as f:
                f.write("".join(traceback.format_exception(type(exc), exc, exc.__traceback__)))
            found[sig] = repro
            print(f"fuzz_session: FINDING {sig}: {str(exc)[:200]!r}\n  reproducer: {repro}", flush=True)
    elapsed = time.monotonic() - start
    print(f"fuzz_session: {execs} inputs in {elapsed:.0f} s ({execs / elapsed:.0f}/s), seed {args.seed}, "
          f"{len(found)} distinct findings")
    return 1 if found else 0


if __name__ == "__main__":
    sys.exit(main())
