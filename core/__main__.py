"""``python -m core SUBCOMMAND ...``: the core's command line (one subparser per stage)."""

import argparse
import sys

from . import cli_detect


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m core",
                                     description="Likeness core command line.")
    sub = parser.add_subparsers(dest="command", required=True)
    cli_detect.add_parser(sub)
    args = parser.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
