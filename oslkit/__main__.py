"""``python -m oslkit``: run an experiment (Hydra) or a subcommand such as ``plugins``."""

from __future__ import annotations

import os
import sys


def main() -> int:
    from .app import main as app_main

    try:
        return app_main(sys.argv[1:])
    except BrokenPipeError:  # output piped into `head` and the like: stop quietly
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 141


if __name__ == "__main__":
    sys.exit(main())
