"""rtcore command-line interface."""
from __future__ import annotations

import argparse
import sys


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="rtcore", description=__doc__)
    sub = parser.add_subparsers(dest="cmd", required=True)
    p_run = sub.add_parser("run", help="run the embedded default (filter demo until the runtime lands)")
    p_run.add_argument("--out", default="runs", help="output directory")
    args = parser.parse_args(argv)
    if args.cmd == "run":
        from planners.demo import main as demo_main

        return demo_main(args.out)
    return 2


if __name__ == "__main__":
    sys.exit(main())
