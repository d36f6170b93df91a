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


# ---------------------------------------------------------------- the robot-side ROS nodes
HARDWARE = FOLDER.parents[2] / "hardware"
#: the robot-side Python of both ROS front-ends: nodes, the ROS 2 launch file and setup.py
ROBOT_FILES = sorted([*HARDWARE.glob("ros1/*.py"), *HARDWARE.glob("ros2/*.py")])
#: what each may import besides the standard library
ROBOT_IMPORTS = {
    "ros1/oslkit_sensor_node.py": {"rospy", "serial", "geometry_msgs", "diagnostic_msgs"},
    "ros2/oslkit_sensor_node.py": {"rclpy", "rcl_interfaces", "serial", "geometry_msgs",
                                   "diagnostic_msgs"},
    "ros2/oslkit_sensors.launch.py": {"launch", "launch_ros"},
    "ros2/setup.py": {"setuptools"},
}


def _imports(path: Path) -> set[str]:
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0:
            names.add((node.module or "").split(".")[0])
    return names


def test_the_robot_side_ros_code_needs_at_most_python_3_8():
    """Noetic's Python is 3.8, Humble's 3.10: both front-ends stay 3.8-compatible."""
    assert {str(p.relative_to(HARDWARE)) for p in ROBOT_FILES} == set(ROBOT_IMPORTS)
    vermin = shutil.which("vermin", path=str(Path(sys.executable).parent)) or shutil.which("vermin")
    assert vermin, "vermin is not installed: pip install 'oslkit[test]'"
    proc = subprocess.run([vermin, "--no-tips", "--violations", "-t=3.8-", "--eval-annotations",
                           *map(str, ROBOT_FILES)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_the_robot_side_ros_code_imports_only_the_standard_library_ros_and_pyserial():
    stdlib = set(sys.stdlib_module_names) | {"__future__"}
    for path in ROBOT_FILES:
        allowed = stdlib | ROBOT_IMPORTS[str(path.relative_to(HARDWARE))]
        assert _imports(path) <= allowed, f"{path.name} imports {_imports(path) - allowed}"
