"""Helpers that test modules import (``from testenv import cli_env``): kept out of conftest.py,
because a module named ``conftest`` is ambiguous when tests/report/conftest.py was imported
first (both are plain ``conftest`` on sys.path)."""

from __future__ import annotations

import csv
import os
import subprocess
import sys
from pathlib import Path
from typing import Sequence

import pytest

#: how long pip may take to build and install a small distribution
PIP_TIMEOUT_S = 180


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


# Exits non-zero, saying why, when this environment cannot build a wheel without the network.
_CAN_BUILD = """
import importlib.util, sys
if importlib.util.find_spec("setuptools") is None:
    sys.exit(print("setuptools is not importable") or 1)
import setuptools.command
if (importlib.util.find_spec("setuptools.command.bdist_wheel") is None
        and importlib.util.find_spec("wheel") is None):
    sys.exit(print("setuptools is older than 70.1 and the 'wheel' package is missing") or 1)
# last: looking pip up switches off setuptools' distutils shim
if importlib.util.find_spec("pip") is None:
    sys.exit(print("pip is not installed") or 1)
"""


def pip_install_offline(sources: Sequence[Path], target: Path, cwd: Path) -> None:
    """pip-install the distributions in ``sources`` into the folder ``target``: offline, no
    dependencies, no build isolation (oslkit and setuptools are the test environment's).

    Nothing is installed into the test environment itself: the distributions live in
    ``target`` and are seen only by subprocesses given it on PYTHONPATH, so they cannot leak
    into other tests. Skips the test where this environment cannot build a wheel offline."""
    # Probe in a subprocess: importing setuptools here would patch distutils in the test process.
    probe = subprocess.run([sys.executable, "-c", _CAN_BUILD], capture_output=True, text=True,
                           timeout=PIP_TIMEOUT_S)
    if probe.returncode != 0:
        pytest.skip("pip cannot build offline without build isolation: "
                    + (probe.stdout.strip() or probe.stderr.strip()[-300:]))
    cmd = [sys.executable, "-m", "pip", "install", "--no-deps", "--no-build-isolation",
           "--no-index", "--disable-pip-version-check", "--no-input", "--quiet",
           "--target", str(target), *map(str, sources)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=PIP_TIMEOUT_S, cwd=cwd)
    assert proc.returncode == 0, (
        f"pip could not install {', '.join(Path(s).name for s in sources)} (exit "
        f"{proc.returncode}):\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}")
