"""Packs the add-on folder (Python files and the compiled module) into an installable zip."""
import os
import sys
import zipfile

src, dest = sys.argv[1], sys.argv[2]
tmp = dest + ".tmp"
with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
    for root, dirs, files in os.walk(src):
        dirs[:] = [d for d in dirs if d != "__pycache__"]
        for f in sorted(files):
            if f.endswith((".py", ".so", ".json")):
                full = os.path.join(root, f)
                z.write(full, os.path.join("sinew", os.path.relpath(full, src)))
os.replace(tmp, dest)
