"""Command line: ``python -m core <command> ...`` (``--help`` lists the commands)."""

import argparse
import sys

from . import cli_detect
from .errors import LikenessError


def build_parser():
    parser = argparse.ArgumentParser(prog="python -m core", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    cli_detect.add_parser(sub)          # detect: faces of an image or a video as JSON
    return parser


def main(argv=None):
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except LikenessError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
