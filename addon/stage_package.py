"""Mirrors the add-on's Python sources into the package staged in the build tree.

    python3 stage_package.py SRC_DIR STAGE_DIR STAMP

Run on every build (cheap: one stat per file). Copies the .py and .json files of SRC_DIR
that are new or changed into STAGE_DIR and deletes the staged files whose source is gone
(with their __pycache__ entries), so a module removed or renamed in the sources cannot
still be imported from the build tree. What CMake builds into STAGE_DIR, the compiled module
(`_native*.so`) and the render templates (`templates/*.blend`), is left alone. STAMP is touched whenever the staged package changed,
so the add-on zip is packed again only then."""
import os
import shutil
import sys

STAGED = (".py", ".json")
MODULE_PREFIX = "_native"
MODULE_SUFFIXES = (".so", ".pyd")
TEMPLATES = "templates"


def sources(src):
    """Relative paths of the files to stage."""
    out = set()
    for root, dirs, files in os.walk(src):
        dirs[:] = [d for d in dirs if d != "__pycache__"]
        for f in files:
            if f.endswith(STAGED):
                out.add(os.path.relpath(os.path.join(root, f), src))
    return out


def is_built(rel):
    parent, name = os.path.split(rel)
    return ((parent == "" and name.startswith(MODULE_PREFIX) and name.endswith(MODULE_SUFFIXES))
            or (parent == TEMPLATES and name.endswith(".blend")))


def stale(rel, wanted):
    """Whether a staged file has no source any more."""
    parent, name = os.path.split(rel)
    if os.path.basename(parent) == "__pycache__":
        # mod.cpython-311.pyc belongs to mod.py beside the __pycache__ folder.
        return os.path.join(os.path.dirname(parent), name.split(".", 1)[0] + ".py") not in wanted
    return rel not in wanted and not is_built(rel)


def copy(src_file, dest_file):
    os.makedirs(os.path.dirname(dest_file), exist_ok=True)
    tmp = dest_file + ".tmp"
    shutil.copy2(src_file, tmp)  # keeps the mtime: an unchanged file is not copied again
    os.replace(tmp, dest_file)   # a test importing meanwhile never sees half a file


def stage(src, dest):
    """Brings dest up to date; returns (copied, removed) relative paths."""
    wanted = sources(src)
    copied, removed = [], []
    for rel in sorted(wanted):
        s, d = os.path.join(src, rel), os.path.join(dest, rel)
        st = os.stat(s)
        try:
            dt = os.stat(d)
            if (dt.st_size, dt.st_mtime_ns) == (st.st_size, st.st_mtime_ns):
                continue
        except FileNotFoundError:
            pass
        copy(s, d)
        copied.append(rel)
    for root, dirs, files in os.walk(dest, topdown=False):
        for f in files:
            rel = os.path.relpath(os.path.join(root, f), dest)
            if stale(rel, wanted):
                os.remove(os.path.join(root, f))
                if not rel.endswith(".pyc"):
                    removed.append(rel)
        if root != dest and not os.listdir(root):
            os.rmdir(root)
    return copied, removed


def main(argv):
    if len(argv) != 3:
        print(__doc__.splitlines()[2].strip(), file=sys.stderr)
        return 2
    src, dest, stamp = (os.path.abspath(a) for a in argv)
    os.makedirs(dest, exist_ok=True)
    copied, removed = stage(src, dest)
    if copied or removed or not os.path.exists(stamp):
        if copied or removed:
            print(f"sinew: staged {len(copied)} file(s), removed {len(removed)} stale "
                  f"({', '.join(removed) or 'none'}) in {dest}")
        with open(stamp, "w") as f:
            f.write("\n".join(sorted(sources(src))) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
