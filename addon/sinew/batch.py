"""Batch entry point: `blender -b -P <package>/sinew/batch.py -- SESSION.json` (the staged
package `build/addon`, or where the add-on is installed).

Runs a whole saved session in Blender (headless stages, Cycles render) and exits non-zero
with a message on a bad session."""

import os
import sys


def main(argv):
    if len(argv) != 1:
        print(f"usage: blender -b -P {__file__} -- SESSION.json", file=sys.stderr)
        return 2
    import sinew
    from sinew.blender import batch
    from sinew.errors import REPORTED

    try:
        sinew.register()
    except ValueError:
        pass  # already registered (enabled as an add-on in these preferences)
    try:
        batch.run(argv[0])
    except REPORTED as e:
        print(f"sinew: error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    args = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    code = main(args)
    sys.stdout.flush()
    os._exit(code)  # Blender would otherwise keep running or exit 0
