"""Packs the staged add-on package (Python files, the compiled module, the render templates) into
an installable zip.

    python3 make_zip.py STAGE_DIR/sinew DEST.zip

The entries are `sinew/...`, in a fixed order."""
import os
import sys
import zipfile

src, dest = sys.argv[1], sys.argv[2]
tmp = dest + ".tmp"
with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
    for root, dirs, files in os.walk(src):
        dirs[:] = sorted(d for d in dirs if d != "__pycache__")
        for f in sorted(files):
            if f.endswith((".py", ".so", ".json", ".blend")):
                full = os.path.join(root, f)
                z.write(full, os.path.join("sinew", os.path.relpath(full, src)))
os.replace(tmp, dest)
