"""Command line: `python3 -m sinew run SESSION.json [--out DIR]` runs a session headless."""

import argparse
import sys

from .errors import REPORTED
from .session import load_session, run_session


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python3 -m sinew", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run a session file headless (no render)")
    run.add_argument("session", help="session JSON file")
    run.add_argument("--out", help="output folder (default: the session's output.dir)")
    args = parser.parse_args(argv)
    try:
        session, base = load_session(args.session)
        run_session(session, base, args.out)
    except REPORTED as e:
        print(f"sinew: error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
