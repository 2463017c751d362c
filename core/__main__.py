"""``python -m core <command> ...``: the command lines of ``core.cli``."""

import sys

from .cli import main

if __name__ == "__main__":
    sys.exit(main())
