"""Helpers that test modules import (``from testenv import cli_env``): kept out of conftest.py,
because a module named ``conftest`` is ambiguous when tests/report/conftest.py was imported
first (both are plain ``conftest`` on sys.path)."""

from __future__ import annotations

import csv
import os
from pathlib import Path


def cli_env(cache_dir: Path) -> dict[str, str]:
    """The environment of a CLI subprocess: UTF-8 output, the test cache, no colour codes."""
    env = dict(os.environ)
    env.update(PYTHONIOENCODING="utf-8", OSLKIT_CACHE_DIR=str(cache_dir), NO_COLOR="1",
               PYTHONUNBUFFERED="1")
    return env


def data_rows(path: Path) -> list[dict[str, str]]:
    """The rows of a CSV file, as dicts keyed by its header."""
    with open(path, newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))
