"""The protocol parsers run on the robot's own Python (3.8, Ubuntu 20.04 + Noetic) with the
standard library only: vermin checks the minimum version, an import scan the dependencies."""

from __future__ import annotations

import ast
import shutil
import subprocess
import sys
from pathlib import Path

import oslkit_plugins.turtlebot3.protocols as protocols

FOLDER = Path(protocols.__file__).parent


def test_protocols_need_at_most_python_3_8():
    # vermin has no `python -m` entry: its script sits next to this Python's
    vermin = shutil.which("vermin", path=str(Path(sys.executable).parent)) or shutil.which("vermin")
    assert vermin, "vermin is not installed: pip install 'oslkit[test]'"
    proc = subprocess.run([vermin, "--no-tips", "--violations", "-t=3.8-", "--eval-annotations",
                           str(FOLDER)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_protocols_import_only_the_standard_library():
    allowed = set(sys.stdlib_module_names) | {"__future__"}
    for path in FOLDER.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                names = [node.module or ""]
            else:
                continue
            for name in names:
                assert name.split(".")[0] in allowed, f"{path.name} imports {name}"
